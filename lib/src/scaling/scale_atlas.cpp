// Mapping an atlas bone by bone (Challis 1995, Application 2).

#include "osteoscale/core/error.h"
#include "osteoscale/fit/error_prediction.h"
#include "osteoscale/scaling/scaling.h"
#include "osteoscale/core/text_fields.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <set>

namespace osteoscale {

BoneMapping BoneMapping::fromFit(const FitResult& fit) {
  BoneMapping mapping;
  mapping.transform = fit.transform;
  mapping.model = PointModel::fromSimilarity(fit);
  mapping.mirrored = fit.mirrored;
  mapping.fiducials = FiducialConfiguration::fromSourceMoments(fit.moments);
  mapping.rms = fit.rms;
  mapping.fle = estimateFle(fit.rms, fit.usedLandmarks(), fit.options.mode);
  return mapping;
}

Eigen::Vector3d BoneMapping::apply(const Eigen::Vector3d& x) const {
  return model.kind == ModelKind::Similarity ? transform.apply(x) : model.apply(x);
}

double BoneMapping::treFactor2(const Eigen::Vector3d& x) const {
  if (model.kind != ModelKind::Similarity) return model.treFactor2(x);
  const double factor = fiducials.predictTre(x, 1.0);
  return factor * factor;
}

Eigen::Matrix3d BoneMapping::linearPart() const {
  return model.kind == ModelKind::Similarity ? Eigen::Matrix3d(transform.scale * transform.rotation) : model.linearPart();
}

MapError BoneMapping::mapError(const Eigen::Vector3d& x) const {
  if (!surface_error.empty()) return surface_error.errorAt(x);
  MapError error;
  const double factor2 = treFactor2(x);
  // Landmarks alone cannot tell the picking error from the shape misfit at them: the
  // map's error lies between error_fle sqrt(q) (all picking, FWM eq. 46) and error_fle
  // (all misfit, which no landmark refit removes). The geometric mean is within a factor
  // q^(-1/4) of either (docs/math.md, "Without meshes").
  error.value = model.kind == ModelKind::TpsSurface ? error_fle : error_fle * std::pow(factor2, 0.25);
  error.extrapolated = model.kind != ModelKind::TpsSurface && factor2 > 1.0;
  error.surface_distance = std::numeric_limits<double>::quiet_NaN();
  return error;
}

std::string BoneMapping::mapErrorSource() const {
  if (!surface_error.empty()) return "surfaces";
  return std::isfinite(error_fle) ? "landmarks" : "";
}

std::string ScaledPoint::frame() const {
  if (mapped) return "subject";
  return omitted ? "omitted" : "atlas " + specimen_body;
}

namespace {

/// @p replacement in the case pattern of @p original: all upper, capitalised, or lower.
std::string matchCase(const std::string& original, const std::string& replacement) {
  const bool all_upper = std::all_of(original.begin(), original.end(), [](unsigned char c) { return !std::islower(c); });
  std::string out = replacement;
  if (all_upper) {
    std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  } else if (std::isupper(static_cast<unsigned char>(original.front())) && !out.empty()) {
    out[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(out[0])));
  }
  return out;
}

bool isSeparator(char c) { return c == '_' || c == '.' || c == '-' || c == ' '; }

/// An atlas read in the wrong unit keeps its shape but not its size: its points on a
/// bone then span a tiny fraction (or many times) of what the bone's landmarks span.
/// Attachments may cluster, so only a factor of 30 (m against mm or cm) is flagged,
/// and a spread over 3x the landmarks' (docs/units.md).
void checkAtlasSpread(const AtlasTable& atlas, const std::map<std::string, BoneMapping>& bones,
                      std::vector<Warning>& warnings) {
  for (const auto& [body, mapping] : bones) {
    std::vector<Eigen::Vector3d> points;
    for (const AtlasMuscle& muscle : atlas.muscles) {
      for (const AtlasPoint& point : muscle.points) {
        if (point.body == body && !point.omitted) points.push_back(point.position);
      }
    }
    const double landmark_radius = std::sqrt(mapping.fiducials.variances.sum());
    if (points.size() < 3 || !(landmark_radius > 0.0)) continue;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : points) mean += p / static_cast<double>(points.size());
    double sum2 = 0.0;
    for (const auto& p : points) sum2 += (p - mean).squaredNorm();
    const double radius = std::sqrt(sum2 / static_cast<double>(points.size()));
    const double ratio = landmark_radius / radius;
    if (ratio < 30.0 && ratio > 1.0 / 3.0) continue;
    const std::string mix_up = unitMixUp(ratio, 3.0);
    warnings.emplace_back(WarningCode::AtlasPointsSpread, fmt::format(
        "the {} atlas points on '{}' spread {:.4g} mm (RMS about their centre, read as {}), the bone's landmarks "
        "{:.4g} mm: {:.3g} times {}{}; if the atlas is in another unit, declare it (--units, `units` under [atlas], "
        "or a `# unit:` line)",
        points.size(), body, radius, unitName(atlas.file_unit), landmark_radius, std::max(ratio, 1.0 / ratio),
        ratio > 1.0 ? "less" : "more", mix_up.empty() ? "" : fmt::format(", as between {}", mix_up)));
  }
}

}  // namespace

namespace {

/// Calls @p piece(text, is_token) for each token of @p name and each separator between
/// them, in order (SideLabels: tokens are separated by '_', '.', '-' or ' ').
template <typename Piece>
void splitTokens(const std::string& name, Piece piece) {
  std::size_t i = 0;
  while (i < name.size()) {
    if (isSeparator(name[i])) {
      piece(name.substr(i++, 1), false);
      continue;
    }
    std::size_t end = i;
    while (end < name.size() && !isSeparator(name[end])) ++end;
    piece(name.substr(i, end - i), true);
    i = end;
  }
}

}  // namespace

std::string SideLabels::swap(const std::string& name) const {
  std::string out;
  splitTokens(name, [&](const std::string& token, bool is_token) {
    std::string replaced = token;
    for (const auto& [a, b] : pairs) {
      if (!is_token) break;
      if (text::lowercase(token) == text::lowercase(a)) replaced = matchCase(token, b);
      else if (text::lowercase(token) == text::lowercase(b)) replaced = matchCase(token, a);
      else continue;
      break;
    }
    out += replaced;
  });
  return out;
}

std::string SideLabels::withoutSideTokens(const std::string& name) const {
  std::string out;
  splitTokens(name, [&](const std::string& token, bool is_token) {
    const bool side = std::any_of(pairs.begin(), pairs.end(), [&](const auto& pair) {
      return text::lowercase(token) == text::lowercase(pair.first) || text::lowercase(token) == text::lowercase(pair.second);
    });
    if (is_token && !side) out += (out.empty() ? "" : " ") + token;
  });
  return out;
}

std::string SideLabels::sideOf(const std::string& name) const {
  std::string side;
  splitTokens(name, [&](const std::string& token, bool is_token) {
    for (const auto& [right, left] : pairs) {
      if (!is_token || !side.empty()) break;
      if (text::lowercase(token) == text::lowercase(right)) side = "right";
      if (text::lowercase(token) == text::lowercase(left)) side = "left";
    }
  });
  return side;
}

SideLabels SideLabels::parse(std::string_view text) {
  SideLabels labels;
  labels.pairs.clear();
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string_view item = text.substr(start, comma - start);
    const std::size_t colon = item.find(':');
    if (colon == std::string_view::npos || colon == 0 || colon + 1 == item.size()) {
      throw InvalidArgumentError(fmt::format("side labels '{}': each pair must read a:b, as in r:l,right:left", text));
    }
    labels.pairs.emplace_back(std::string(item.substr(0, colon)), std::string(item.substr(colon + 1)));
    start = comma + 1;
  }
  return labels;
}

namespace {

using BoneMappings = std::map<std::string, BoneMapping>;

/// @p input without the muscles that have no point on a fitted bone.
AtlasTable onlyFitted(const AtlasTable& input, const BoneMappings& bones) {
  AtlasTable atlas = input;
  const auto touches_fit = [&](const AtlasMuscle& muscle) {
    return std::any_of(muscle.points.begin(), muscle.points.end(),
                       [&](const AtlasPoint& p) { return !p.omitted && bones.count(p.body) != 0; });
  };
  atlas.muscles.erase(std::remove_if(atlas.muscles.begin(), atlas.muscles.end(),
                                     [&](const AtlasMuscle& m) { return !touches_fit(m); }),
                      atlas.muscles.end());
  return atlas;
}

/// Per bone without a mapping, the muscles with a point on it.
std::map<std::string, std::vector<std::string>> musclesOnUnfittedBones(const AtlasTable& atlas,
                                                                       const BoneMappings& bones) {
  std::map<std::string, std::vector<std::string>> missing;
  for (const AtlasMuscle& muscle : atlas.muscles) {
    for (const AtlasPoint& point : muscle.points) {
      if (bones.count(point.body) == 0 && !point.omitted) {
        auto& list = missing[point.body];
        if (list.empty() || list.back() != muscle.name) list.push_back(muscle.name);
      }
    }
  }
  return missing;
}

/// One atlas point through its bone's mapping, with its predicted TRE and error; a point
/// of a bone without one stays in the atlas frame (kept or omitted), and one the table's
/// scaling left out stays out.
ScaledPoint scalePoint(const AtlasPoint& point, const BoneMappings& bones, const ScalingOptions& options,
                       ScaledMuscle& muscle, std::set<bool>& mirror_states) {
  ScaledPoint p;
  p.role = point.role;
  p.specimen_body = point.body;
  p.subject_body = point.body;
  p.specimen = point.position;
  const auto bone = point.omitted ? bones.end() : bones.find(point.body);
  if (point.omitted || bone == bones.end()) {
    if (!point.omitted) p.subject = point.position;
    p.predicted_tre = std::numeric_limits<double>::quiet_NaN();
    p.predicted_error = std::numeric_limits<double>::quiet_NaN();
    p.map_error = std::numeric_limits<double>::quiet_NaN();
    p.omitted = point.omitted || !options.keep_unmapped;
    muscle.mapped = false;
    return p;
  }
  const BoneMapping& m = bone->second;
  p.subject = m.apply(point.position);
  // FLE is measured in the subject frame; the configuration's shape ratio d/f is the same
  // in either frame, so the prediction is made at the specimen point.
  const double factor2 = m.treFactor2(point.position);  // (TRE / FLE)^2
  const double tre_fle = m.model.kind == ModelKind::Similarity ? m.fle : m.error_fle;
  p.predicted_tre = tre_fle * std::sqrt(factor2);
  const MapError error = m.mapError(point.position);
  p.map_error = error.value;
  p.map_error_source = m.mapErrorSource();
  p.error_extrapolated = error.extrapolated;
  p.attachment_sd = options.attachment_sd;
  p.predicted_error = std::hypot(p.map_error, options.attachment_sd);
  p.mapped = true;
  if (m.mirrored) p.subject_body = options.side_labels.swap(point.body);
  mirror_states.insert(m.mirrored);
  return p;
}

/// A muscle relabelled onto the other side: its unmapped points are on bones no fit
/// carries over, so the other side's coordinates would be wrong there (a right origin on
/// the pelvis is not the left's): each takes its own side's, the atlas counterpart's
/// point of the same role, or is left out where the atlas has none.
/// @return how many were left out
std::size_t takeCounterpartPoints(ScaledMuscle& out, const AtlasMuscle& muscle,
                                  const std::map<std::string, const AtlasMuscle*>& atlas_muscle,
                                  const ScalingOptions& options) {
  std::size_t without_counterpart = 0;
  const auto counterpart = atlas_muscle.find(out.subject_name);
  for (ScaledPoint& p : out.points) {
    if (p.mapped || p.omitted) continue;
    const AtlasPoint* own = nullptr;
    if (counterpart != atlas_muscle.end() && counterpart->second != &muscle) {
      for (const AtlasPoint& q : counterpart->second->points) {
        if (q.role == p.role && !q.omitted) own = &q;
      }
    }
    if (own != nullptr) {
      p.specimen = p.subject = own->position;
      p.specimen_body = p.subject_body = own->body;
    } else {
      p.subject_body = options.side_labels.swap(p.specimen_body);
      p.omitted = true;
      ++without_counterpart;
    }
  }
  return without_counterpart;
}

/// A muscle mapped onto the other side takes the place of the atlas's own muscle of that
/// name when no fit maps that one, so that no muscle is listed twice; a name still used
/// twice is a warning.
void dropReplacedMuscles(ScaledAtlas& scaled) {
  const auto any_mapped = [](const ScaledMuscle& m) {
    return std::any_of(m.points.begin(), m.points.end(), [](const ScaledPoint& p) { return p.mapped; });
  };
  std::set<std::string> mapped_names;
  for (const ScaledMuscle& muscle : scaled.muscles) {
    if (any_mapped(muscle)) mapped_names.insert(muscle.subject_name);
  }
  scaled.muscles.erase(std::remove_if(scaled.muscles.begin(), scaled.muscles.end(),
                                      [&](const ScaledMuscle& m) {
                                        return mapped_names.count(m.subject_name) != 0 && !any_mapped(m);
                                      }),
                       scaled.muscles.end());
  std::map<std::string, int> uses;
  for (const ScaledMuscle& muscle : scaled.muscles) ++uses[muscle.subject_name];
  for (const auto& [name, count] : uses) {
    if (count > 1) {
      scaled.warnings.emplace_back(WarningCode::AtlasNamesRepeated, fmt::format(
          "{} muscles are called '{}' after side relabelling: the atlas holds both sides; consider --only-fitted",
          count, name));
    }
  }
}

/// Per bone without a fit: how many of its points, of which muscles, are left out or kept.
void warnUnfittedBones(ScaledAtlas& scaled, const std::map<std::string, std::vector<std::string>>& missing,
                       const ScalingOptions& options) {
  // Counted in the atlas, among the muscles listed: on a mirror an unmapped point takes
  // its counterpart's coordinates and body, and counted there it was always 0.
  std::set<std::string> listed;
  for (const ScaledMuscle& m : scaled.muscles) listed.insert(m.specimen_name);
  for (const auto& [body, all_muscles] : missing) {
    // Of the muscles still listed: the atlas's own muscle that a mirrored one replaced is not.
    std::vector<std::string> muscles;
    for (const std::string& name : all_muscles) {
      if (listed.count(name) != 0) muscles.push_back(name);
    }
    if (muscles.empty()) continue;
    std::size_t points = 0;
    for (const AtlasMuscle& m : scaled.atlas.muscles) {
      if (listed.count(m.name) == 0) continue;
      for (const AtlasPoint& p : m.points) points += !p.omitted && p.body == body;
    }
    // Kept as asked, they are a note; left out, a warning, since the table then lacks them.
    std::string text = fmt::format(
        "no fit for bone '{}': its {} point(s) of {} muscle(s) ({}) are {}", body, points, muscles.size(),
        fmt::format("{}{}", fmt::join(muscles.begin(), muscles.begin() + std::min<std::ptrdiff_t>(muscles.size(), 8), ", "),
                    muscles.size() > 8 ? ", ..." : ""),
        options.keep_unmapped ? "kept unmapped, in the atlas frame of that bone"
                              : "left out; fit that bone too, or keep them unmapped (--keep-unmapped, keep_unmapped)");
    if (options.keep_unmapped) {
      scaled.notes.push_back(std::move(text));
    } else {
      scaled.warnings.emplace_back(WarningCode::AtlasBoneUnfitted, std::move(text));
    }
  }
}

}  // namespace

std::vector<std::string> AtlasTable::bodies() const {
  std::vector<std::string> names;
  std::set<std::string> seen;
  for (const AtlasMuscle& muscle : muscles) {
    for (const AtlasPoint& point : muscle.points) {
      if (seen.insert(point.body).second) names.push_back(point.body);
    }
  }
  for (const std::string& body : other_bodies) {
    if (seen.insert(body).second) names.push_back(body);
  }
  return names;
}

void checkAtlasBodies(const AtlasTable& atlas, const std::vector<std::string>& fitted) {
  const std::vector<std::string> known = atlas.bodies();
  for (const std::string& body : fitted) {
    if (std::find(known.begin(), known.end(), body) != known.end()) continue;
    const std::vector<std::string> nearest = text::nearestNames(body, known);
    throw InvalidArgumentError(fmt::format(
        "the atlas '{}' has no body '{}', so its fit would map nothing{}; its bodies are {}", atlas.origin,
        text::printable(body),
        nearest.empty() ? std::string() : fmt::format(" (did you mean {}?)", fmt::join(nearest, " or ")),
        fmt::format("{}{}", fmt::join(known.begin(), known.begin() + std::min<std::ptrdiff_t>(known.size(), 12), ", "),
                    known.size() > 12 ? ", ..." : "")));
  }
}

ScaledAtlas scaleAtlas(const AtlasTable& input, const BoneMappings& bones, const ScalingOptions& options) {
  std::vector<std::string> fitted;
  for (const auto& [body, mapping] : bones) fitted.push_back(body);
  checkAtlasBodies(input, fitted);
  const AtlasTable atlas = options.only_fitted ? onlyFitted(input, bones) : input;
  const std::map<std::string, std::vector<std::string>> missing = musclesOnUnfittedBones(atlas, bones);
  ScaledAtlas scaled;
  scaled.atlas = atlas;
  checkAtlasSpread(atlas, bones, scaled.warnings);
  // The atlas's own muscles by name: a mirrored muscle's unmapped points take their own
  // side's coordinates from its counterpart here.
  std::map<std::string, const AtlasMuscle*> atlas_muscle;
  for (const AtlasMuscle& muscle : input.muscles) atlas_muscle.emplace(muscle.name, &muscle);
  std::size_t without_counterpart = 0;
  for (const AtlasMuscle& muscle : atlas.muscles) {
    ScaledMuscle out;
    out.specimen_name = muscle.name;
    out.extra_values = muscle.extra_values;
    std::set<bool> mirror_states;
    for (const AtlasPoint& point : muscle.points) out.points.push_back(scalePoint(point, bones, options, out, mirror_states));
    // Relabel the muscle only when every mapped bone of it mirrors; a muscle across a
    // mirrored and an unmirrored bone keeps its name and is reported.
    const bool mirrored = mirror_states.size() == 1 && *mirror_states.begin();
    out.subject_name = mirrored ? options.side_labels.swap(muscle.name) : muscle.name;
    if (mirrored) without_counterpart += takeCounterpartPoints(out, muscle, atlas_muscle, options);
    if (mirror_states.size() == 2) {
      scaled.warnings.emplace_back(
          WarningCode::AtlasMuscleMixedMirror,
          fmt::format("muscle '{}' spans a mirrored and an unmirrored bone; its name is kept", muscle.name));
    }
    const ScaledPoint& origin = out.points.front();
    const ScaledPoint& insertion = out.points.back();
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const bool same_bone = origin.specimen_body == insertion.specimen_body;
    out.specimen_length = same_bone ? (insertion.specimen - origin.specimen).norm() : nan;
    out.subject_length = same_bone && out.mapped ? (insertion.subject - origin.subject).norm() : nan;
    scaled.muscles.push_back(std::move(out));
  }
  if (without_counterpart > 0) {
    scaled.warnings.emplace_back(WarningCode::AtlasCounterpartMissing, fmt::format(
        "{} unmapped point(s) of mirrored muscles are left out: the atlas has no counterpart muscle to give their own "
        "side's coordinates, and the other side's would be wrong",
        without_counterpart));
  }
  dropReplacedMuscles(scaled);
  warnUnfittedBones(scaled, missing, options);
  return scaled;
}

}  // namespace osteoscale
