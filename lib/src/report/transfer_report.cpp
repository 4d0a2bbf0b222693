// The JSON of a landmark transfer (`landmarks transfer --json`, fits/<bone>.transfer.json).

#include "osteoscale/report/transfer_report.h"

#include "json_numbers.h"
#include "osteoscale/core/version.h"
#include "report/json_documents.h"

#include <nlohmann/json.hpp>

namespace osteoscale {

using report_detail::matrix3;
using report_detail::number;
using report_detail::vector3;

std::string landmarkTransferJson(const LandmarkTransfer& transfer) {
  nlohmann::json landmarks = nlohmann::json::array();
  for (const TransferredLandmark& t : transfer.landmarks) {
    landmarks.push_back({{"name", t.name},
                         {"atlas_name", t.atlas_name},
                         {"position", vector3(t.position)},
                         {"mapped", vector3(t.mapped)},
                         {"surface_distance", t.surface_distance},
                         {"predicted_error", t.error.value},
                         {"extrapolated", t.error.extrapolated}});
  }
  const GlobalAlignment& a = transfer.alignment;
  const nlohmann::json pose = {
      {"scale", a.transform.scale},
      {"rotation", matrix3(a.transform.rotation)},
      {"translation", vector3(a.transform.translation)},
      {"handedness", std::string(handednessName(a.handedness))},
      {"candidates", a.candidates},
      {"coarse_rms", a.coarse_rms},
      {"runner_up_rms", number(a.runner_up_rms)},
      {"decisiveness", number(a.decisiveness())},
      {"surface_after", {{"mean", a.after.mean}, {"rms", a.after.rms}, {"p95", a.after.p95}, {"max", a.after.max}}}};
  const nlohmann::json json = {{"version", version()},
                               {"unit", "mm"},
                               {"model", std::string(modelKindName(transfer.model))},
                               {"mirrored", transfer.mirrored},
                               {"pose", pose},
                               {"landmarks", landmarks},
                               {"warnings", warningsToJson(transfer.warnings)},
                               {"notes", transfer.notes}};
  return formatJson(json);
}

}  // namespace osteoscale
