#include "osteoscale/meshio/mesh.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <thread>

#include <cmath>
#include <limits>
#include <utility>

namespace osteoscale {

double signedVolume(const TriangleMesh& mesh) {
  double six_volume = 0.0;
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f));
    const Eigen::Vector3d b = mesh.vertices.col(mesh.faces(1, f));
    const Eigen::Vector3d c = mesh.vertices.col(mesh.faces(2, f));
    six_volume += a.dot(b.cross(c));
  }
  return six_volume / 6.0;
}

namespace {

/// Items grouped by their smallest vertex (a counting sort: one pass to count, one to
/// place), each group then sorted on its own. A vertex has a handful of edges and faces,
/// so this is O(F) with small sorts, and far more cache-friendly than sorting all keys.
template <typename Item>
struct ByVertex {
  std::vector<std::size_t> start;  ///< group v is items[start[v] .. start[v + 1])
  std::vector<Item> items;

  /// Calls @p f(v, item) for every item of the mesh, twice: to count, then to place.
  template <typename ForEach>
  ByVertex(Eigen::Index vertices, ForEach for_each) : start(static_cast<std::size_t>(vertices) + 1, 0) {
    for_each([&](std::size_t v, const Item&) { ++start[v + 1]; });
    for (std::size_t v = 1; v < start.size(); ++v) start[v] += start[v - 1];
    items.resize(start.back());
    std::vector<std::size_t> next(start.begin(), start.end() - 1);
    for_each([&](std::size_t v, const Item& item) { items[next[v]++] = item; });
  }

  /// Sorts each group, then calls @p run(count) for every run of equal items.
  template <typename OnRun>
  void runs(OnRun on_run) {
    for (std::size_t v = 0; v + 1 < start.size(); ++v) {
      const auto begin = items.begin() + static_cast<std::ptrdiff_t>(start[v]);
      const auto end = items.begin() + static_cast<std::ptrdiff_t>(start[v + 1]);
      std::sort(begin, end);
      for (auto i = begin; i != end;) {
        auto j = i;
        while (j != end && *j == *i) ++j;
        on_run(static_cast<std::size_t>(j - i));
        i = j;
      }
    }
  }
};

}  // namespace

MeshDiagnostics diagnoseMesh(const TriangleMesh& mesh) {
  MeshDiagnostics d;
  d.vertices = mesh.vertexCount();
  d.faces = mesh.faceCount();
  if (d.vertices > 0) {
    d.bounds_min = mesh.vertices.rowwise().minCoeff();
    d.bounds_max = mesh.vertices.rowwise().maxCoeff();
  }
  for (Eigen::Index f = 0; f < d.faces; ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f));
    const Eigen::Vector3d b = mesh.vertices.col(mesh.faces(1, f));
    const Eigen::Vector3d c = mesh.vertices.col(mesh.faces(2, f));
    if ((b - a).cross(c - a).squaredNorm() == 0.0) ++d.degenerate_faces;
  }
  // An undirected edge is its larger vertex in the group of its smaller; a face is its
  // two larger vertices in the group of its smallest. Equal items are uses of one edge,
  // copies of one face. The faces are counted on a second core meanwhile.
  std::thread faces([&] {
    ByVertex<std::uint64_t> by_vertex(d.vertices, [&](auto&& emit) {
      for (Eigen::Index f = 0; f < d.faces; ++f) {
        std::array<int, 3> v{mesh.faces(0, f), mesh.faces(1, f), mesh.faces(2, f)};
        std::sort(v.begin(), v.end());
        emit(static_cast<std::size_t>(v[0]), (static_cast<std::uint64_t>(v[1]) << 32) | static_cast<std::uint32_t>(v[2]));
      }
    });
    by_vertex.runs([&](std::size_t copies) { d.duplicate_faces += static_cast<Eigen::Index>(copies - 1); });
  });
  ByVertex<int> edges(d.vertices, [&](auto&& emit) {
    for (Eigen::Index f = 0; f < d.faces; ++f) {
      for (int k = 0; k < 3; ++k) {
        const int u = mesh.faces(k, f), v = mesh.faces((k + 1) % 3, f);
        emit(static_cast<std::size_t>(std::min(u, v)), std::max(u, v));
      }
    }
  });
  Eigen::Index boundary = 0, non_manifold = 0;
  edges.runs([&](std::size_t uses) {
    boundary += uses == 1;
    non_manifold += uses > 2;
  });
  faces.join();
  d.boundary_edges = boundary;
  d.non_manifold_edges = non_manifold;
  d.signed_volume = signedVolume(mesh);
  return d;
}

std::vector<Warning> meshDefectWarnings(const std::string& origin, const MeshDiagnostics& d) {
  std::vector<Warning> warnings;
  if (d.duplicate_faces > 0) {
    warnings.emplace_back(WarningCode::MeshDuplicateFaces, fmt::format("mesh '{}' has {} duplicate face(s) (the same three vertices as another face); "
                                   "MeshLab's 'Remove Duplicate Faces' removes them",
                                   origin, d.duplicate_faces));
  }
  if (d.non_manifold_edges > 0) {
    warnings.emplace_back(WarningCode::MeshNonManifoldEdges, fmt::format("mesh '{}' has {} non-manifold edge(s) shared by more than two faces; MeshLab's "
                                   "'Repair non Manifold Edges' repairs them",
                                   origin, d.non_manifold_edges));
  }
  if (d.degenerate_faces > 0) {
    warnings.emplace_back(WarningCode::MeshZeroAreaFaces, fmt::format("mesh '{}' has {} zero-area face(s) (of {}); MeshLab's 'Remove Zero Area Faces' "
                                   "removes them",
                                   origin, d.degenerate_faces, d.faces));
  }
  return warnings;
}

double enclosedVolume(const TriangleMesh& mesh) {
  const MeshDiagnostics d = diagnoseMesh(mesh);
  if (!d.clean()) {
    throw InvalidArgumentError(fmt::format(
        "mesh '{}' encloses no well-defined volume: {} boundary edge(s), {} non-manifold edge(s), {} duplicate face(s), "
        "{} zero-area face(s); close and repair it first (MeshLab: 'Remove Duplicate Faces', 'Repair non Manifold "
        "Edges', 'Remove Zero Area Faces', 'Close Holes')",
        mesh.origin, d.boundary_edges, d.non_manifold_edges, d.duplicate_faces, d.degenerate_faces));
  }
  return d.signed_volume;
}

namespace {

/// The root of @p v in a union-find forest, with path halving.
Eigen::Index findRoot(std::vector<Eigen::Index>& parent, Eigen::Index v) {
  while (parent[static_cast<std::size_t>(v)] != v) {
    parent[static_cast<std::size_t>(v)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(v)])];
    v = parent[static_cast<std::size_t>(v)];
  }
  return v;
}

}  // namespace

std::vector<TriangleMesh> meshShells(const TriangleMesh& mesh) {
  const auto vertices = static_cast<std::size_t>(mesh.vertexCount());
  std::vector<Eigen::Index> parent(vertices);
  for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) parent[static_cast<std::size_t>(v)] = v;
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    const Eigen::Index a = findRoot(parent, mesh.faces(0, f));
    for (int k = 1; k < 3; ++k) parent[static_cast<std::size_t>(findRoot(parent, mesh.faces(k, f)))] = a;
  }
  // Each root's faces, the roots in ascending order, in arrays: a CT mesh's millions of
  // faces through a std::map were most of this function's time.
  std::vector<Eigen::Index> root_of_face(static_cast<std::size_t>(mesh.faceCount()));
  std::vector<std::size_t> faces_at_root(vertices, 0);
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    root_of_face[static_cast<std::size_t>(f)] = findRoot(parent, mesh.faces(0, f));
    ++faces_at_root[static_cast<std::size_t>(root_of_face[static_cast<std::size_t>(f)])];
  }
  std::vector<std::size_t> group_of_root(vertices, 0);
  std::vector<std::vector<Eigen::Index>> groups;
  for (std::size_t v = 0; v < vertices; ++v) {
    if (faces_at_root[v] == 0) continue;
    group_of_root[v] = groups.size();
    groups.emplace_back().reserve(faces_at_root[v]);
  }
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    groups[group_of_root[static_cast<std::size_t>(root_of_face[static_cast<std::size_t>(f)])]].push_back(f);
  }
  std::stable_sort(groups.begin(), groups.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  std::vector<TriangleMesh> shells;
  std::vector<Eigen::Index> index(vertices, -1);  // mesh vertex -> shell vertex, for the shell being built
  for (std::size_t k = 0; k < groups.size(); ++k) {
    TriangleMesh shell;
    shell.file_unit = mesh.file_unit;
    shell.origin = groups.size() == 1 ? mesh.origin : fmt::format("{} shell {} of {}", mesh.origin, k + 1, groups.size());
    std::vector<Eigen::Index> used;  // the shell's vertices, in the order its faces first name them
    shell.faces.resize(3, static_cast<Eigen::Index>(groups[k].size()));
    for (std::size_t i = 0; i < groups[k].size(); ++i) {
      for (int c = 0; c < 3; ++c) {
        const Eigen::Index v = mesh.faces(c, groups[k][i]);
        Eigen::Index& s = index[static_cast<std::size_t>(v)];
        if (s < 0) {
          s = static_cast<Eigen::Index>(used.size());
          used.push_back(v);
        }
        shell.faces(c, static_cast<Eigen::Index>(i)) = static_cast<int>(s);
      }
    }
    shell.vertices.resize(3, static_cast<Eigen::Index>(used.size()));
    for (std::size_t s = 0; s < used.size(); ++s) {
      shell.vertices.col(static_cast<Eigen::Index>(s)) = mesh.vertices.col(used[s]);
      index[static_cast<std::size_t>(used[s])] = -1;
    }
    shells.push_back(std::move(shell));
  }
  return shells;
}

std::vector<TriangleMesh> significantShells(const TriangleMesh& mesh) {
  std::vector<TriangleMesh> shells = meshShells(mesh);
  // Largest first, so the significant ones are the first few.
  const auto speck = std::find_if(shells.begin(), shells.end(), [&](const TriangleMesh& shell) {
    return shell.faceCount() * 100 < mesh.faceCount();
  });
  shells.erase(speck, shells.end());
  return shells;
}

TriangleMesh mergeMeshes(const std::vector<TriangleMesh>& parts) {
  if (parts.empty()) throw InvalidArgumentError("no meshes to merge");
  if (parts.size() == 1) return parts.front();
  TriangleMesh merged;
  merged.file_unit = parts.front().file_unit;
  Eigen::Index vertices = 0, faces = 0;
  for (const TriangleMesh& part : parts) {
    vertices += part.vertexCount();
    faces += part.faceCount();
  }
  merged.vertices.resize(3, vertices);
  merged.faces.resize(3, faces);
  Eigen::Index v = 0, f = 0;
  for (const TriangleMesh& part : parts) {
    merged.origin += (merged.origin.empty() ? "" : " + ") + part.origin;
    merged.vertices.middleCols(v, part.vertexCount()) = part.vertices;
    merged.faces.middleCols(f, part.faceCount()) = part.faces.array() + static_cast<int>(v);
    merged.warnings.insert(merged.warnings.end(), part.warnings.begin(), part.warnings.end());
    v += part.vertexCount();
    f += part.faceCount();
  }
  return merged;
}

TriangleMesh transformMesh(const TriangleMesh& mesh, const SimilarityTransform& transform) {
  return mapMesh(mesh, [&](const Eigen::Matrix3Xd& v) { return transform.apply(v); }, transform.determinant() < 0.0);
}

TriangleMesh mapMesh(const TriangleMesh& mesh, const std::function<Eigen::Matrix3Xd(const Eigen::Matrix3Xd&)>& map,
                     bool mirrored) {
  TriangleMesh out = mesh;
  out.vertices = map(mesh.vertices);
  if (mirrored) out.faces.row(1).swap(out.faces.row(2));  // keep normals outward
  return out;
}

Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c) {
  // Voronoi regions of the vertices, then the edges, then the face (Ericson 5.1.5).
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + (d1 / (d1 - d3)) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denominator = va + vb + vc;
  if (!(denominator > 0.0)) {  // a degenerate triangle: the closest of its edges
    Eigen::Vector3d best = a;
    for (const auto& [s, t] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}}) {
      const Eigen::Vector3d e = t - s;
      const double length2 = e.squaredNorm();
      const double u = length2 > 0.0 ? std::clamp((p - s).dot(e) / length2, 0.0, 1.0) : 0.0;
      const Eigen::Vector3d q = s + u * e;
      if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
    }
    return best;
  }
  return a + ab * (vb / denominator) + ac * (vc / denominator);
}

SurfacePoint closestSurfacePoint(const TriangleMesh& mesh, const Eigen::Vector3d& point) {
  if (mesh.faceCount() == 0) {
    throw InvalidArgumentError(fmt::format("mesh '{}' has no faces to measure a distance to", mesh.origin));
  }
  SurfacePoint best;
  double best2 = std::numeric_limits<double>::infinity();
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f) {
    const Eigen::Vector3d q = closestPointOnTriangle(point, mesh.vertices.col(mesh.faces(0, f)),
                                                     mesh.vertices.col(mesh.faces(1, f)),
                                                     mesh.vertices.col(mesh.faces(2, f)));
    const double d2 = (q - point).squaredNorm();
    if (d2 < best2) {
      best2 = d2;
      best.position = q;
      best.face = f;
    }
  }
  best.distance = std::sqrt(best2);
  return best;
}

std::vector<LandmarkSurfaceDistance> landmarkSurfaceDistances(const TriangleMesh& mesh, const LandmarkSet& set,
                                                              double threshold) {
  return landmarkSurfaceDistances(SurfaceIndex(mesh), set, threshold);
}

std::vector<LandmarkSurfaceDistance> landmarkSurfaceDistances(const SurfaceIndex& index, const LandmarkSet& set,
                                                              double threshold) {
  std::vector<LandmarkSurfaceDistance> distances;
  for (const Landmark& landmark : set.landmarks) {
    LandmarkSurfaceDistance d;
    d.name = landmark.name;
    d.weight = landmark.weight;
    d.position = landmark.position;
    if (landmark.position.allFinite()) {
      const SurfacePoint surface = index.closest(landmark.position);
      d.surface_point = surface.position;
      d.distance = surface.distance;
      d.far = d.distance > threshold && expectedOnSurface(landmark);
    } else {
      d.surface_point.setConstant(std::numeric_limits<double>::quiet_NaN());
      d.distance = std::numeric_limits<double>::quiet_NaN();
    }
    distances.push_back(d);
  }
  return distances;
}

std::optional<Warning> farFromMeshWarning(const TriangleMesh& mesh, const SurfaceIndex& index,
                                          const std::vector<Eigen::Vector3d>& points, const std::string& what,
                                          LengthUnit points_unit) {
  constexpr double kFarMm = 50.0;  // farther than any attachment or landmark lies from its bone (docs/units.md)
  std::vector<double> distances;
  Eigen::Vector3d low = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), high = -low;
  for (const Eigen::Vector3d& p : points) {
    if (!p.allFinite()) continue;
    distances.push_back(index.closest(p).distance);
    low = low.cwiseMin(p);
    high = high.cwiseMax(p);
  }
  if (distances.empty()) return std::nullopt;
  std::nth_element(distances.begin(), distances.begin() + distances.size() / 2, distances.end());
  const double median = distances[distances.size() / 2];
  if (!(median > kFarMm)) return std::nullopt;
  const Eigen::Vector3d mesh_extent = mesh.extent();
  const double ratio = distances.size() > 1 ? mesh_extent.norm() / (high - low).norm() : 1.0;
  const std::string mix_up = unitMixUp(ratio, 3.0);
  return Warning(WarningCode::PointsOffMesh, fmt::format(
      "{} lie a median {:.4g} mm from the surface of '{}' (points read as {}, mesh as {}){}; declare the unit that "
      "is wrong (--units / --mesh-units, `units` or `mesh_units` in a study, or a `# unit:` line), or check that both are in the "
      "same bone frame",
      what, median, mesh.origin, unitName(points_unit), unitName(mesh.file_unit),
      mix_up.empty() ? "" : fmt::format(": their extents differ {:.3g}-fold, as between {}", std::max(ratio, 1.0 / ratio), mix_up)));
}

LandmarkSet snapLandmarks(const TriangleMesh& mesh, const LandmarkSet& set) {
  LandmarkSet snapped = set;
  const SurfaceIndex index(mesh);
  for (Landmark& landmark : snapped.landmarks) {
    if (landmark.position.allFinite()) landmark.position = index.closest(landmark.position).position;
  }
  return snapped;
}

}  // namespace osteoscale
