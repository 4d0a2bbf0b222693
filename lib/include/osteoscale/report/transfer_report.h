#pragma once
/// @file transfer_report.h
/// A landmark transfer (landmark_transfer.h) in its outputs: the JSON of
/// `landmarks transfer --json`, which `run` also writes as fits/<bone>.transfer.json.

#include "osteoscale/registration/landmark_transfer.h"

#include <string>

namespace osteoscale {

/// {"landmarks": [{name, atlas_name, position, mapped, predicted_error, extrapolated,
/// surface_distance}], "pose": {scale, rotation, translation, handedness, decisiveness,
/// runner_up_rms, coarse_rms, surface_after}, "model", "warnings", "version"}.
std::string landmarkTransferJson(const LandmarkTransfer& transfer);

}  // namespace osteoscale
