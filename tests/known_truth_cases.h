#pragma once
// Known-truth cases for the predicted error at mapped points (docs/math.md, "Predicted
// error at a mapped point"): a bundled bone is the atlas, and its subject is the same bone
// under a stated warp, re-meshed so that no vertex corresponds, with landmarks picked on
// both by the project's rules and picking noise on the subject's. The truth of every
// atlas point is the warp of it.

#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/landmark_rules.h"
#include "osteoscale/meshio/mesh.h"
#include "osteoscale/meshio/mesh_io.h"

#include "test_support.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace osteoscale::testing {

/// A bundled bone with its rules and anatomical frame.
struct AtlasBone {
  std::string name;
  TriangleMesh mesh;
  AnatomicalFrame frame;
  LandmarkRuleSet rules;
};

inline AtlasBone readAtlasBone(const std::string& specimens, const std::string& derivation_file) {
  const LandmarkDerivation derivation = readLandmarkDerivation(specimens + "/" + derivation_file);
  AtlasBone bone;
  bone.name = derivation_file;
  bone.mesh = readMesh(derivation.mesh, derivation.mesh_unit);
  bone.frame = derivationFrame(derivation, bone.mesh);
  bone.rules = readLandmarkRules(derivation.rules);
  return bone;
}

/// A bone with no rules (a pelvis, a fibula): its frame from its principal axes, the
/// longest as superior; its landmarks are then picked by pickedLandmarks().
inline AtlasBone readUnruledBone(const std::string& path, LengthUnit unit) {
  AtlasBone bone;
  bone.name = path;
  bone.mesh = readMesh(path, unit);
  const Eigen::Matrix3Xd centred = bone.mesh.vertices.colwise() - bone.mesh.vertices.rowwise().mean();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> axes(centred * centred.transpose());
  bone.frame.superior = axes.eigenvectors().col(2);
  bone.frame.anterior = axes.eigenvectors().col(1);
  bone.frame.lateral = bone.frame.anterior.cross(bone.frame.superior);
  return bone;
}

/// The bone's landmarks: by its rules, or for a bone without rules @p count vertices
/// spread by farthest-point sampling, as a careful user spreads them.
inline LandmarkSet atlasLandmarks(const AtlasBone& bone, std::size_t count = 10);

/// The kinds of warp: what no map of a simpler kind can follow.
enum class WarpKind { Similarity, Affine, BendWithBumps };

inline const char* warpKindName(WarpKind kind) {
  switch (kind) {
    case WarpKind::Similarity: return "similarity";
    case WarpKind::Affine: return "affine";
    case WarpKind::BendWithBumps: return "bend+bumps";
  }
  return "";
}

/// y = A x + t, then (bend) a quadratic anterior and cubic lateral bend of the long axis,
/// and local bumps along the atlas surface's normal: Gaussians of 2-4 mm over about 20 mm.
struct Warp {
  Eigen::Matrix3d linear = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  // Bend, in the atlas's anatomical frame.
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d anterior = Eigen::Vector3d::UnitX(), superior = Eigen::Vector3d::UnitY(),
                  lateral = Eigen::Vector3d::UnitZ();
  double half_length = 1.0, bend_anterior = 0.0, bend_lateral = 0.0;
  std::vector<Eigen::Vector3d> bump_centres;
  std::vector<double> bump_heights;
  double bump_sd = 10.0;

  /// The warp of an atlas surface point @p x with unit outward normal @p normal.
  Eigen::Vector3d operator()(const Eigen::Vector3d& x, const Eigen::Vector3d& normal) const {
    Eigen::Vector3d p = x;
    for (std::size_t k = 0; k < bump_centres.size(); ++k) {
      p += bump_heights[k] * std::exp(-(x - bump_centres[k]).squaredNorm() / (2 * bump_sd * bump_sd)) * normal;
    }
    const double u = (x - centre).dot(superior) / half_length;
    p += bend_anterior * u * u * anterior + bend_lateral * u * u * u * lateral;
    return linear * p + translation;
  }
};

/// Area-weighted vertex normals, outward for a mesh wound counter-clockwise.
inline Eigen::Matrix3Xd vertexNormals(const TriangleMesh& mesh) {
  Eigen::Matrix3Xd normals = Eigen::Matrix3Xd::Zero(3, mesh.vertexCount());
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f)), b = mesh.vertices.col(mesh.faces(1, f)),
                          c = mesh.vertices.col(mesh.faces(2, f));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    for (int k = 0; k < 3; ++k) normals.col(mesh.faces(k, f)) += n;
  }
  for (Eigen::Index v = 0; v < normals.cols(); ++v) {
    const double norm = normals.col(v).norm();
    if (norm > 0) normals.col(v) /= norm;
  }
  return normals;
}

/// A warp of @p kind, drawn with @p rng, for @p bone.
inline Warp drawWarp(const AtlasBone& bone, WarpKind kind, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Warp warp;
  // Drawn in one order whatever the compiler (randomDraws()): the axis's y, its x, the angle.
  const auto draws = randomDraws<3>(uniform, rng);
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.6 * draws[0], Eigen::Vector3d(draws[1], draws[2], 1).normalized()).toRotationMatrix();
  const double scale = 1.0 + 0.2 * uniform(rng);
  warp.translation = testing::draw3(uniform, rng) * 50.0;
  Eigen::Matrix3d stretch = Eigen::Matrix3d::Identity();
  if (kind != WarpKind::Similarity) {
    // Axis scales of 0.9-1.1 and shears of up to 0.08, in the bone's frame.
    Eigen::Matrix3d frame;
    frame << bone.frame.anterior, bone.frame.superior, bone.frame.lateral;
    Eigen::Matrix3d local = Eigen::Matrix3d::Identity();
    for (int i = 0; i < 3; ++i) local(i, i) = 1.0 + 0.1 * uniform(rng);
    local(0, 1) = 0.08 * uniform(rng);
    local(2, 1) = 0.08 * uniform(rng);
    stretch = frame * local * frame.transpose();
  }
  warp.linear = scale * rotation * stretch;
  warp.anterior = bone.frame.anterior;
  warp.superior = bone.frame.superior;
  warp.lateral = bone.frame.lateral;
  const Eigen::Vector3d centre = bone.mesh.vertices.rowwise().mean();
  warp.centre = centre;
  const Eigen::VectorXd along = bone.frame.superior.transpose() * (bone.mesh.vertices.colwise() - centre);
  warp.half_length = 0.5 * (along.maxCoeff() - along.minCoeff());
  // No real bone is an exact copy of another: every subject has local bumps, of 1-3 mm,
  // and 2-4 mm with the bend.
  const bool bent = kind == WarpKind::BendWithBumps;
  if (bent) {
    warp.bend_anterior = 6.0 * uniform(rng);
    warp.bend_lateral = 4.0 * uniform(rng);
  }
  std::uniform_int_distribution<Eigen::Index> vertex(0, bone.mesh.vertexCount() - 1);
  for (int k = 0; k < 8; ++k) {
    warp.bump_centres.push_back(bone.mesh.vertices.col(vertex(rng)));
    const double sign = uniform(rng) > 0 ? 1 : -1;  // drawn before the height, whatever the compiler
    warp.bump_heights.push_back(sign * ((bent ? 3.0 : 2.0) + uniform(rng)));
  }
  return warp;
}

/// The subject: the atlas mesh re-meshed (each vertex moved to a random point of one of
/// its faces, so that no vertex corresponds), then warped.
inline TriangleMesh warpedSubject(const TriangleMesh& atlas, const Warp& warp, std::mt19937_64& rng) {
  std::vector<Eigen::Index> face_of(static_cast<std::size_t>(atlas.vertexCount()), -1);
  for (Eigen::Index f = 0; f < atlas.faceCount(); ++f) {
    for (int k = 0; k < 3; ++k) face_of[static_cast<std::size_t>(atlas.faces(k, f))] = f;
  }
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  TriangleMesh moved = atlas;
  for (Eigen::Index v = 0; v < atlas.vertexCount(); ++v) {
    const Eigen::Index f = face_of[static_cast<std::size_t>(v)];
    if (f < 0) continue;
    double a = unit(rng), b = unit(rng);
    if (a + b > 1) a = 1 - a, b = 1 - b;
    const Eigen::Vector3d p0 = atlas.vertices.col(atlas.faces(0, f)), p1 = atlas.vertices.col(atlas.faces(1, f)),
                          p2 = atlas.vertices.col(atlas.faces(2, f));
    moved.vertices.col(v) = p0 + a * (p1 - p0) + b * (p2 - p0);
  }
  const Eigen::Matrix3Xd normals = vertexNormals(moved);
  TriangleMesh subject = moved;
  for (Eigen::Index v = 0; v < moved.vertexCount(); ++v) subject.vertices.col(v) = warp(moved.vertices.col(v), normals.col(v));
  subject.origin = "warped " + atlas.origin;
  return subject;
}

/// The subject's anatomical frame: the atlas's carried by the warp's linear part and made
/// orthonormal again (what a user states for the subject's scan).
inline AnatomicalFrame warpedFrame(const AnatomicalFrame& frame, const Warp& warp) {
  AnatomicalFrame out;
  out.superior = (warp.linear * frame.superior).normalized();
  out.anterior = (warp.linear * frame.anterior);
  out.anterior = (out.anterior - out.anterior.dot(out.superior) * out.superior).normalized();
  const double handed = frame.anterior.cross(frame.superior).dot(frame.lateral) > 0 ? 1.0 : -1.0;
  out.lateral = handed * out.anterior.cross(out.superior) * (warp.linear.determinant() > 0 ? 1.0 : -1.0);
  return out;
}

/// Atlas points: @p count vertices by farthest-point sampling, and their normals.
inline std::vector<Eigen::Index> spreadVertices(const TriangleMesh& mesh, std::size_t count) {
  std::vector<Eigen::Index> chosen{0};
  Eigen::VectorXd nearest = (mesh.vertices.colwise() - mesh.vertices.col(0)).colwise().norm();
  while (chosen.size() < count) {
    Eigen::Index far = 0;
    nearest.maxCoeff(&far);
    chosen.push_back(far);
    nearest = nearest.cwiseMin((mesh.vertices.colwise() - mesh.vertices.col(far)).colwise().norm().transpose());
  }
  return chosen;
}

inline LandmarkSet atlasLandmarks(const AtlasBone& bone, std::size_t count) {
  if (!bone.rules.rules.empty()) return deriveLandmarks(bone.mesh, bone.frame, bone.rules);
  std::vector<std::string> names;
  const std::vector<Eigen::Index> picked = spreadVertices(bone.mesh, count);
  Eigen::Matrix3Xd positions(3, static_cast<Eigen::Index>(picked.size()));
  for (std::size_t k = 0; k < picked.size(); ++k) {
    names.push_back("point" + std::to_string(k + 1));
    positions.col(static_cast<Eigen::Index>(k)) = bone.mesh.vertices.col(picked[k]);
  }
  return landmarksFromArrays(names, positions, std::vector<double>(picked.size(), 1.0), bone.name);
}

/// The subject's landmarks before picking noise: by the rules in the warped frame, or for a
/// bone without rules the warp of the atlas's, moved onto the subject's surface.
inline LandmarkSet subjectLandmarks(const AtlasBone& bone, const LandmarkSet& atlas, const Warp& warp,
                                    const TriangleMesh& subject) {
  if (!bone.rules.rules.empty()) return deriveLandmarks(subject, warpedFrame(bone.frame, warp), bone.rules);
  const Eigen::Matrix3Xd normals = vertexNormals(bone.mesh);
  LandmarkSet out = atlas;
  for (Landmark& landmark : out.landmarks) {
    Eigen::Index nearest = 0;
    (bone.mesh.vertices.colwise() - landmark.position).colwise().squaredNorm().minCoeff(&nearest);
    landmark.position = warp(landmark.position, normals.col(nearest));
  }
  return snapLandmarks(subject, out);
}

}  // namespace osteoscale::testing
