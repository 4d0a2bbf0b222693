#pragma once
/// @file opensim_report.h
/// What `model lengths` and the Scale Tool path of `scale` print and write
/// (docs/opensim.md): every musculotendon length in the default pose, and what scaling
/// a model changed (fibre and tendon slack lengths, masses).

#include "osteoscale/opensim/fitted_model.h"
#include "osteoscale/opensim/kinematics.h"
#include "osteoscale/opensim/scale_tool.h"

#include <string>
#include <vector>

namespace osteoscale {

/// What `model lengths --json` writes: {"model": FILE, "pose": "default" or {COORD: value
/// as given (degrees or metres)}, "unit": "m", "muscles": [{"muscle", "length" (m, null
/// when it cannot be computed), "active_points", "wraps", "wrapped" (those it wraps over in
/// the pose), "unsupported", "moment_arms": {COORD: m}}]}
std::string formatMusculotendonLengthsJson(const PoseMeasurement& measured, const std::string& model);

/// One line per muscle: name, length in mm, its moment arms in mm, active points, and why
/// a length is missing.
std::string formatMusculotendonLengths(const PoseMeasurement& measured, const std::string& model);

/// What `scale --changes-json` writes for the Scale Tool path: {"muscles": [{"muscle",
/// "length_before", "length_after", "ratio", "scaled", "optimal_fiber_length": [before,
/// after], "tendon_slack_length": [before, after]}], "bodies": [{"body", "mass": [before,
/// after]}], "model_mass": [before, after], "warnings": [...]}
std::string formatScaledMechanicsJson(const ScaledMechanics& scaled);

/// The bodies' factors and masses, and the @p largest muscles whose fibre lengths
/// changed most, as a table.
std::string formatScaledMechanics(const ScaledMechanics& scaled, const ModelScalingOptions& options,
                                  std::size_t largest = 10);

/// A fitted model's changes, as `scale --changes-json` and `run` (model/changes.json) write
/// them: {"frames": [{"atlas_body", "body", "mirrored", "similarity", "scale", "origin"
/// (mm, subject), "axes" (rows)}], "joints": [{"joint", "parent", "child", "from_parent",
/// "from_child" (mm), "distance", "bound"}], then formatScaledMechanicsJson()'s keys.
std::string formatScaledModelJson(const ScaledModel& scaled);

/// What `scale --fit ... --osim` prints: each body's frame, the joint checks, and the
/// largest fibre-length changes.
std::string formatScaledModel(const ScaledModel& scaled, std::size_t largest = 10);

}  // namespace osteoscale
