// What `model lengths` and the Scale Tool path of `scale` write (opensim_report.h).

#include "report/json_documents.h"

#include "json_numbers.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>

namespace osteoscale {

namespace {

using report_detail::number;

nlohmann::json beforeAfter(const std::optional<double>& before, const std::optional<double>& after) {
  if (!before) return nullptr;
  return {number(*before), number(after.value_or(*before))};
}

double fibreChange(const MuscleScaling& m) {
  if (!m.optimal_fiber_length_before || !m.optimal_fiber_length_after) return 0.0;
  return *m.optimal_fiber_length_after / *m.optimal_fiber_length_before - 1.0;
}

}  // namespace

nlohmann::json musculotendonLengthsJson(const PoseMeasurement& measured, const std::string& model) {
  nlohmann::json muscles = nlohmann::json::array();
  for (std::size_t m = 0; m < measured.lengths.size(); ++m) {
    const MusculotendonLength& l = measured.lengths[m];
    nlohmann::json entry{{"muscle", l.muscle}, {"length", number(l.length)}, {"active_points", l.active_points},
                         {"wraps", l.wraps}, {"wrapped", l.wrapped}};
    if (!l.unsupported.empty()) entry["unsupported"] = l.unsupported;
    if (!measured.moment_arms.empty()) {
      nlohmann::json arms = nlohmann::json::object();
      for (const auto& [coordinate, values] : measured.moment_arms) arms[coordinate] = number(values[m]);
      entry["moment_arms"] = std::move(arms);
    }
    muscles.push_back(std::move(entry));
  }
  nlohmann::json pose = "default";
  if (!measured.given.empty()) {
    pose = nlohmann::json::object();
    for (const auto& [coordinate, value] : measured.given) pose[coordinate] = number(value);
  }
  return {{"model", model}, {"pose", std::move(pose)}, {"unit", "m"}, {"muscles", std::move(muscles)}};
}

std::string formatMusculotendonLengthsJson(const PoseMeasurement& measured, const std::string& model) {
  return formatJson(musculotendonLengthsJson(measured, model));
}

std::string formatMusculotendonLengths(const PoseMeasurement& measured, const std::string& model) {
  std::vector<std::string> given;
  for (const auto& [coordinate, value] : measured.given) given.push_back(fmt::format("{}={}", coordinate, value));
  std::string out = fmt::format("{}: {} muscle(s), musculotendon lengths in {}\n", model, measured.lengths.size(),
                                given.empty() ? "the default pose" : fmt::format("the pose {}", fmt::join(given, " ")));
  std::string arm_headers;
  for (const auto& entry : measured.moment_arms) arm_headers += fmt::format(" {:>14}", "r " + entry.first);
  out += fmt::format("  {:<20} {:>10}{}  {}\n", "muscle", "length mm", arm_headers, "active points");
  std::size_t missing = 0;
  for (std::size_t m = 0; m < measured.lengths.size(); ++m) {
    const MusculotendonLength& l = measured.lengths[m];
    if (!std::isfinite(l.length)) {
      ++missing;
      out += fmt::format("  {:<20} {:>10}  not computed: {}\n", l.muscle, "-", l.unsupported);
      continue;
    }
    std::string arms;
    for (const auto& entry : measured.moment_arms) arms += fmt::format(" {:>14.3f}", 1000.0 * entry.second[m]);
    out += fmt::format("  {:<20} {:>10.2f}{}  {}{}\n", l.muscle, 1000.0 * l.length, arms, fmt::join(l.active_points, " "),
                       l.wrapped.empty() ? "" : fmt::format("  over {}", fmt::join(l.wrapped, ", ")));
  }
  if (!measured.moment_arms.empty()) out += "moment arms (r) in mm: -dL/dq per radian, or per metre of a translation\n";
  if (missing > 0) out += fmt::format("{} length(s) not computed\n", missing);
  return out;
}

nlohmann::json scaledMechanicsJson(const ScaledMechanics& scaled) {
  nlohmann::json muscles = nlohmann::json::array();
  for (const MuscleScaling& m : scaled.muscles) {
    nlohmann::json entry{{"muscle", m.muscle},
                         {"length_before", number(m.length_before)},
                         {"length_after", number(m.length_after)},
                         {"ratio", number(m.length_after / m.length_before)},
                         {"scaled", m.scaled},
                         {"optimal_fiber_length", beforeAfter(m.optimal_fiber_length_before, m.optimal_fiber_length_after)},
                         {"tendon_slack_length", beforeAfter(m.tendon_slack_length_before, m.tendon_slack_length_after)}};
    if (!m.reason.empty()) entry["reason"] = m.reason;
    muscles.push_back(std::move(entry));
  }
  nlohmann::json bodies = nlohmann::json::array();
  for (const BodyMassScaling& b : scaled.bodies) {
    bodies.push_back({{"body", b.body}, {"mass", {number(b.mass_before), number(b.mass_after)}}});
  }
  return {{"unit", "m, kg"},
          {"muscles", std::move(muscles)},
          {"bodies", std::move(bodies)},
          {"model_mass", {number(scaled.model_mass_before), number(scaled.model_mass_after)}},
          {"warnings", warningsToJson(scaled.warnings)},
          {"notes", scaled.notes}};
}

std::string formatScaledMechanicsJson(const ScaledMechanics& scaled) { return formatJson(scaledMechanicsJson(scaled)); }

namespace {

/// The mass line and the table of the largest fibre-length changes.
std::string formatMuscleChanges(const ScaledMechanics& scaled, std::size_t largest) {
  std::string out = fmt::format("model mass {:.3f} kg -> {:.3f} kg ({})\n", scaled.model_mass_before,
                                scaled.model_mass_after,
                                scaled.subject_mass ? "the subject's, distributed as the generic model's"
                                             : "each scaled body's mass by its volume");
  std::vector<const MuscleScaling*> changed;
  for (const MuscleScaling& m : scaled.muscles) {
    if (m.scaled) changed.push_back(&m);
  }
  std::sort(changed.begin(), changed.end(), [](const MuscleScaling* a, const MuscleScaling* b) {
    return std::abs(fibreChange(*a)) > std::abs(fibreChange(*b));
  });
  out += fmt::format("{} of {} muscles' fibre and tendon slack lengths scaled by their length ratio", changed.size(),
                     scaled.muscles.size());
  if (changed.empty()) return out + "\n";
  out += fmt::format("; the {} largest changes:\n", std::min(largest, changed.size()));
  out += fmt::format("  {:<20} {:>12} {:>12} {:>8}\n", "muscle", "fibre mm", "tendon mm", "change");
  for (std::size_t i = 0; i < std::min(largest, changed.size()); ++i) {
    const MuscleScaling& m = *changed[i];
    out += fmt::format("  {:<20} {:>12} {:>12} {:>+7.2f}%\n", m.muscle,
                       fmt::format("{:.1f}->{:.1f}", 1000.0 * m.optimal_fiber_length_before.value_or(NAN),
                                   1000.0 * m.optimal_fiber_length_after.value_or(NAN)),
                       fmt::format("{:.1f}->{:.1f}", 1000.0 * m.tendon_slack_length_before.value_or(NAN),
                                   1000.0 * m.tendon_slack_length_after.value_or(NAN)),
                       100.0 * fibreChange(m));
  }
  return out;
}

}  // namespace

std::string formatScaledMechanics(const ScaledMechanics& scaled, const ModelScalingOptions& options,
                                  std::size_t largest) {
  std::string out = fmt::format("scaled {} body(ies) as OpenSim's Scale Tool does:\n", options.bodies.size());
  for (const auto& [body, scaling] : options.bodies) {
    const Eigen::Vector3d f = scaling.stretch.diagonal();
    out += fmt::format("  {:<12} factors {:.6g} {:.6g} {:.6g}\n", body, f.x(), f.y(), f.z());
  }
  return out + formatMuscleChanges(scaled, largest);
}

nlohmann::json scaledModelJson(const ScaledModel& scaled) {
  nlohmann::json frames = nlohmann::json::array();
  for (const SubjectBodyFrame& f : scaled.frames) {
    frames.push_back({{"atlas_body", f.atlas_body},
                      {"body", f.body},
                      {"mirrored", f.mirrored},
                      {"similarity", f.similarity},
                      {"scale", f.similarity ? number(f.scale) : nlohmann::json(nullptr)},
                      {"origin", report_detail::vector3(f.origin)},
                      {"axes", report_detail::matrix3(f.axes)}});
  }
  nlohmann::json joints = nlohmann::json::array();
  for (const JointCentreCheck& j : scaled.joints) {
    joints.push_back({{"joint", j.joint},
                      {"parent", j.parent_body},
                      {"child", j.child_body},
                      {"from_parent", report_detail::vector3(j.from_parent)},
                      {"from_child", report_detail::vector3(j.from_child)},
                      {"distance", number(j.distance)},
                      {"bound", number(j.bound)}});
  }
  nlohmann::json out{{"unit", "mm in the subject's frame; m and kg in the model"}, {"frames", frames}, {"joints", joints}};
  const nlohmann::json mechanics = scaledMechanicsJson(scaled.mechanics);
  for (const auto& [key, value] : mechanics.items()) {
    if (key != "unit") out[key] = value;
  }
  return out;
}

std::string formatScaledModelJson(const ScaledModel& scaled) { return formatJson(scaledModelJson(scaled)); }

std::string formatScaledModel(const ScaledModel& scaled, std::size_t largest) {
  std::string out;
  for (const SubjectBodyFrame& f : scaled.frames) {
    out += fmt::format("  {:<10} {}in the subject's frame: origin ({:.1f}, {:.1f}, {:.1f}) mm, {}\n", f.body,
                       f.mirrored ? fmt::format("(mirrored from {}) ", f.atlas_body) : "", f.origin.x(), f.origin.y(),
                       f.origin.z(),
                       f.similarity ? fmt::format("scaled by {:.4f} as the Scale Tool would", f.scale)
                                    : std::string("its locations through the fitted map"));
  }
  for (const JointCentreCheck& j : scaled.joints) {
    out += fmt::format("  joint {}: the fits of {} and {} put its centre {:.1f} mm apart (bound {:.1f} mm)\n", j.joint,
                       j.parent_body, j.child_body, j.distance, j.bound);
  }
  return out + formatMuscleChanges(scaled.mechanics, largest);
}

}  // namespace osteoscale
