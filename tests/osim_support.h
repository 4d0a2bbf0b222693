#pragma once
// The bundled OpenSim models, read once per test binary.

#include "osteoscale/opensim/opensim.h"

#include <string>

namespace osteoscale::testing {

/// OpenSim's generic gait2392, and subject01: gait2392 after OpenSim's Scale Tool.
inline const std::string kGait2392 = std::string(OSTEOSCALE_SPECIMENS) + "/gait2392-right/gait2392_millard2012muscle.osim";
inline const std::string kSubject01 = std::string(OSTEOSCALE_SPECIMENS) + "/gait2392-subject01/subject01.osim";

inline const OsimModel& gait2392() {
  static const OsimModel model = readOsimModel(kGait2392);
  return model;
}

inline const OsimModel& subject01() {
  static const OsimModel model = readOsimModel(kSubject01);
  return model;
}

}  // namespace osteoscale::testing
