#include "osteoscale/landmarks.h"

namespace osteoscale {

const Landmark* LandmarkSet::find(std::string_view name) const {
  for (const Landmark& landmark : landmarks) {
    if (landmark.name == name) return &landmark;
  }
  return nullptr;
}

}  // namespace osteoscale
