// Rule-based landmarks on bone meshes, read from TOML (toml++).

#include "osteoscale/meshio/landmark_rules.h"

#include "osteoscale/core/error.h"

#include <array>
#include <Eigen/Dense>
#include <fmt/format.h>
#include <toml++/toml.h>

#include <cmath>

namespace osteoscale {

namespace {

constexpr const char* kAxes[3] = {"anterior", "superior", "lateral"};

std::size_t lineOf(const toml::node& node) { return node.source().begin.line; }

[[noreturn]] void fail(const std::string& origin, const toml::node& node, const std::string& what) {
  throw ParseError(origin, lineOf(node), what);
}

toml::table parseToml(const std::filesystem::path& path) {
  try {
    return toml::parse_file(path.string());
  } catch (const toml::parse_error& e) {
    throw ParseError(path.string(), e.source().begin.line, fmt::format("not valid TOML: {}", e.description()));
  }
}

std::string requiredString(const toml::table& table, const char* key, const std::string& origin) {
  const toml::node* node = table.get(key);
  if (node == nullptr) throw ParseError(origin, lineOf(table), fmt::format("missing key '{}'", key));
  if (!node->is_string()) fail(origin, *node, fmt::format("'{}' must be a string", key));
  return node->as_string()->get();
}

Eigen::Vector3d vector3(const toml::node& node, const std::string& origin, const std::string& key) {
  const toml::array* array = node.as_array();
  if (array == nullptr || array->size() != 3) fail(origin, node, fmt::format("'{}' must be [x, y, z]", key));
  Eigen::Vector3d v;
  for (std::size_t k = 0; k < 3; ++k) {
    const auto value = (*array)[k].value<double>();
    if (!value || !std::isfinite(*value)) fail(origin, node, fmt::format("'{}'[{}] is not a finite number", key, k));
    v(static_cast<Eigen::Index>(k)) = *value;
  }
  return v;
}

int axisIndex(std::string_view name, const std::string& origin, const toml::node& node) {
  for (int k = 0; k < 3; ++k) {
    if (name == kAxes[k]) return k;
  }
  fail(origin, node, fmt::format("unknown axis '{}' (use anterior, superior or lateral)", name));
}

LengthUnit unitOf(const toml::table& table, const char* key, const std::string& origin) {
  const toml::node* node = table.get(key);
  if (node == nullptr) return LengthUnit::Millimetre;
  if (!node->is_string()) fail(origin, *node, fmt::format("'{}' must be a string", key));
  try {
    return parseLengthUnit(node->as_string()->get());
  } catch (const InvalidArgumentError& e) {
    fail(origin, *node, e.what());
  }
}

std::string describeDirection(const Eigen::Vector3d& direction) {
  std::string text;
  for (int k = 0; k < 3; ++k) {
    if (direction(k) == 0.0) continue;
    if (!text.empty()) text += " + ";
    text += fmt::format("{:g} {}", direction(k), kAxes[k]);
  }
  return text;
}

std::string describeRegion(const LandmarkRule& rule) {
  std::string text;
  for (int k = 0; k < 3; ++k) {
    if (rule.region_low(k) == 0.0 && rule.region_high(k) == 1.0) continue;
    if (!text.empty()) text += ", ";
    text += fmt::format("{} {:g}-{:g}", kAxes[k], rule.region_low(k), rule.region_high(k));
  }
  return text.empty() ? "the whole bone" : text;
}

}  // namespace

LandmarkRuleSet readLandmarkRules(const std::filesystem::path& path) {
  const std::string origin = path.string();
  const toml::table root = parseToml(path);
  LandmarkRuleSet set;
  set.origin = origin;
  const toml::array* landmarks = root["landmark"].as_array();
  if (landmarks == nullptr) throw ParseError(origin, 0, "no [[landmark]] tables");
  for (const toml::node& entry : *landmarks) {
    const toml::table* table = entry.as_table();
    if (table == nullptr) fail(origin, entry, "each landmark must be a table");
    LandmarkRule rule;
    rule.name = requiredString(*table, "name", origin);
    for (const LandmarkRule& other : set.rules) {
      if (other.name == rule.name) fail(origin, entry, fmt::format("duplicate landmark '{}'", rule.name));
    }
    rule.definition = requiredString(*table, "definition", origin);
    const std::string kind = requiredString(*table, "rule", origin);
    if (kind == "extreme") rule.kind = LandmarkRule::Kind::Extreme;
    else if (kind == "sphere_centre") rule.kind = LandmarkRule::Kind::SphereCentre;
    else if (kind == "centroid") rule.kind = LandmarkRule::Kind::Centroid;
    else fail(origin, *table->get("rule"), fmt::format("unknown rule '{}' (use extreme, sphere_centre or centroid)", kind));
    if (const toml::node* direction = table->get("direction")) {
      const toml::table* weights = direction->as_table();
      if (weights == nullptr) fail(origin, *direction, "'direction' must be a table such as { anterior = 1 }");
      for (const auto& [axis, weight] : *weights) {
        const auto value = weight.value<double>();
        if (!value) fail(origin, weight, fmt::format("direction weight of '{}' is not a number", axis.str()));
        rule.direction(axisIndex(axis.str(), origin, weight)) = *value;
      }
    }
    if (rule.kind == LandmarkRule::Kind::Extreme && rule.direction.norm() == 0.0) {
      fail(origin, entry, fmt::format("landmark '{}': an extreme rule needs a non-zero direction", rule.name));
    }
    if (const toml::node* region = table->get("region")) {
      const toml::table* ranges = region->as_table();
      if (ranges == nullptr) fail(origin, *region, "'region' must be a table such as { superior = [0.9, 1.0] }");
      for (const auto& [axis, range] : *ranges) {
        const toml::array* bounds = range.as_array();
        const int k = axisIndex(axis.str(), origin, range);
        if (bounds == nullptr || bounds->size() != 2 || !(*bounds)[0].value<double>() || !(*bounds)[1].value<double>()) {
          fail(origin, range, fmt::format("region '{}' must be [low, high]", axis.str()));
        }
        rule.region_low(k) = *(*bounds)[0].value<double>();
        rule.region_high(k) = *(*bounds)[1].value<double>();
        if (!(rule.region_low(k) < rule.region_high(k))) {
          fail(origin, range, fmt::format("region '{}': low must be below high", axis.str()));
        }
      }
    }
    set.rules.push_back(rule);
  }
  return set;
}

namespace {

/// The frame's axes must be orthogonal, within half a degree: a wrong axis (anterior given
/// where superior is meant) otherwise picks landmarks on the wrong part of the bone.
void checkFrame(const AnatomicalFrame& frame, const toml::table& table, const std::string& origin) {
  const std::array<std::pair<int, int>, 3> pairs{{{0, 1}, {0, 2}, {1, 2}}};
  const Eigen::Vector3d* axes[3] = {&frame.anterior, &frame.superior, &frame.lateral};
  constexpr double kMaxCosine = 0.0087;  // cos(89.5 degrees)
  for (const auto& [a, b] : pairs) {
    const double cosine = axes[a]->dot(*axes[b]);
    if (std::abs(cosine) > kMaxCosine) {
      fail(origin, *table.get(kAxes[b]),
           fmt::format("[frame] '{}' and '{}' are {:.1f} degrees apart, not 90: the frame's axes must be orthogonal "
                       "(anterior, superior and lateral of the bone, in the mesh's coordinates)",
                       kAxes[a], kAxes[b], std::acos(std::clamp(cosine, -1.0, 1.0)) * 180.0 / M_PI));
    }
  }
}

}  // namespace

LandmarkDerivation readLandmarkDerivation(const std::filesystem::path& path) {
  const std::string origin = path.string();
  const toml::table root = parseToml(path);
  const std::filesystem::path folder = path.parent_path();
  LandmarkDerivation d;
  d.mesh = (folder / requiredString(root, "mesh", origin)).lexically_normal();
  d.mesh_unit = unitOf(root, "mesh_units", origin);
  d.rules = (folder / requiredString(root, "rules", origin)).lexically_normal();
  d.output = (folder / requiredString(root, "output", origin)).lexically_normal();
  d.output_unit = unitOf(root, "output_units", origin);
  const toml::table* frame = root["frame"].as_table();
  if (frame == nullptr) throw ParseError(origin, 0, "missing table [frame] (anterior, superior, lateral)");
  Eigen::Vector3d* axes[3] = {&d.frame.anterior, &d.frame.superior, &d.frame.lateral};
  for (int k = 0; k < 3; ++k) {
    const toml::node* node = frame->get(kAxes[k]);
    if (node == nullptr) throw ParseError(origin, lineOf(*frame), fmt::format("[frame] has no '{}'", kAxes[k]));
    *axes[k] = vector3(*node, origin, kAxes[k]);
    if (axes[k]->norm() == 0.0) fail(origin, *node, fmt::format("[frame] '{}' is zero", kAxes[k]));
    axes[k]->normalize();
  }
  if (const toml::node* align = frame->get("align_long_axis")) {
    if (!align->is_boolean()) fail(origin, *align, "'align_long_axis' must be true or false");
    d.align_long_axis = align->as_boolean()->get();
  }
  checkFrame(d.frame, *frame, origin);
  if (const toml::node* side = root.get("side")) {
    if (!side->is_string() || (side->as_string()->get() != "left" && side->as_string()->get() != "right")) {
      fail(origin, *side, "'side' must be \"left\" or \"right\"");
    }
    d.side = side->as_string()->get();
    if (d.side != d.frame.side()) {
      const Eigen::Vector3d expected = (d.side == "right" ? 1.0 : -1.0) * d.frame.anterior.cross(d.frame.superior);
      fail(origin, *frame->get("lateral"),
           fmt::format("[frame] lateral = [{:.3g}, {:.3g}, {:.3g}] makes the frame of a {} bone, but side = \"{}\": "
                       "for a {} bone lateral is {}anterior x superior, [{:.3g}, {:.3g}, {:.3g}]",
                       d.frame.lateral.x(), d.frame.lateral.y(), d.frame.lateral.z(), d.frame.side(), d.side, d.side,
                       d.side == "right" ? "" : "-", expected.x(), expected.y(), expected.z()));
    }
  }
  return d;
}

AnatomicalFrame alignToLongAxis(const TriangleMesh& mesh, const AnatomicalFrame& frame) {
  const Eigen::Vector3d mean = mesh.vertices.rowwise().mean();
  const Eigen::Matrix3Xd centred = mesh.vertices.colwise() - mean;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(centred * centred.transpose());
  AnatomicalFrame aligned;
  aligned.superior = solver.eigenvectors().col(2);  // the largest eigenvalue
  if (aligned.superior.dot(frame.superior) < 0.0) aligned.superior = -aligned.superior;
  aligned.anterior = (frame.anterior - frame.anterior.dot(aligned.superior) * aligned.superior).normalized();
  // Right-handed (anterior, superior, lateral) for a right bone, left-handed for a left
  // one: keep whichever side the given frame calls lateral.
  aligned.lateral = aligned.anterior.cross(aligned.superior);
  if (aligned.lateral.dot(frame.lateral) < 0.0) aligned.lateral = -aligned.lateral;
  return aligned;
}

AnatomicalFrame derivationFrame(const LandmarkDerivation& derivation, const TriangleMesh& mesh) {
  return derivation.align_long_axis ? alignToLongAxis(mesh, derivation.frame) : derivation.frame;
}

LandmarkSet deriveLandmarks(const TriangleMesh& mesh, const AnatomicalFrame& frame, const LandmarkRuleSet& rules) {
  // Anatomical coordinates of every vertex, and their fractions of the bone's extent.
  Eigen::Matrix3d axes;
  axes.row(0) = frame.anterior.transpose();
  axes.row(1) = frame.superior.transpose();
  axes.row(2) = frame.lateral.transpose();
  const Eigen::Matrix3Xd anatomical = axes * mesh.vertices;
  const Eigen::Vector3d low = anatomical.rowwise().minCoeff();
  const Eigen::Vector3d extent = anatomical.rowwise().maxCoeff() - low;
  const Eigen::Matrix3Xd fraction = (anatomical.colwise() - low).array().colwise() / extent.array();

  LandmarkSet set;
  set.origin = mesh.origin;
  set.file_unit = mesh.file_unit;
  for (const LandmarkRule& rule : rules.rules) {
    std::vector<Eigen::Index> region;
    for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
      const Eigen::Vector3d f = fraction.col(v);
      if ((f.array() >= rule.region_low.array()).all() && (f.array() <= rule.region_high.array()).all()) {
        region.push_back(v);
      }
    }
    const std::size_t needed = rule.kind == LandmarkRule::Kind::SphereCentre ? 4 : 1;
    if (region.size() < needed) {
      throw InvalidArgumentError(fmt::format("landmark '{}' ({}): the region {} of '{}' holds {} vertices, {} needed",
                                             rule.name, rules.origin, describeRegion(rule), mesh.origin, region.size(),
                                             needed));
    }
    Landmark landmark;
    landmark.name = rule.name;
    std::string method;
    switch (rule.kind) {
      case LandmarkRule::Kind::Extreme: {
        const Eigen::Vector3d direction = axes.transpose() * rule.direction.normalized();
        Eigen::Index best = region.front();
        for (Eigen::Index v : region) {
          if (direction.dot(mesh.vertices.col(v)) > direction.dot(mesh.vertices.col(best))) best = v;
        }
        landmark.position = mesh.vertices.col(best);
        method = fmt::format("extreme vertex along {} within {} (vertex {})", describeDirection(rule.direction),
                             describeRegion(rule), best);
        break;
      }
      case LandmarkRule::Kind::SphereCentre: {
        // |p|^2 = 2 c.p + (r^2 - |c|^2): linear in (c, k), solved by least squares.
        Eigen::MatrixXd a(region.size(), 4);
        Eigen::VectorXd b(region.size());
        for (std::size_t i = 0; i < region.size(); ++i) {
          const Eigen::Vector3d p = mesh.vertices.col(region[i]);
          a.row(static_cast<Eigen::Index>(i)) << 2.0 * p.transpose(), 1.0;
          b(static_cast<Eigen::Index>(i)) = p.squaredNorm();
        }
        const Eigen::Vector4d solution = a.colPivHouseholderQr().solve(b);
        landmark.position = solution.head<3>();
        const double radius = std::sqrt(std::max(0.0, solution(3) + landmark.position.squaredNorm()));
        method = fmt::format("centre of the least-squares sphere through the {} vertices within {} (radius {:.2f} mm)",
                             region.size(), describeRegion(rule), radius);
        break;
      }
      case LandmarkRule::Kind::Centroid: {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (Eigen::Index v : region) sum += mesh.vertices.col(v);
        landmark.position = sum / static_cast<double>(region.size());
        method = fmt::format("centroid of the {} vertices within {}", region.size(), describeRegion(rule));
        break;
      }
    }
    // An extreme vertex lies on the surface; a sphere centre or centroid lies inside.
    landmark.extra = {{"definition", rule.definition},
                      {"method", method},
                      {"on_surface", rule.kind == LandmarkRule::Kind::Extreme ? "yes" : "no"}};
    set.landmarks.push_back(std::move(landmark));
  }
  return set;
}

}  // namespace osteoscale
