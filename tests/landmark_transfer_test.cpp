// Landmark transfer and global alignment against known truth (docs/registration.md,
// "Landmark transfer"): bundled CT bones under warps with no landmark to start from:
// similarities turned by up to 180 degrees, scaled 0.7-1.4x and moved anywhere, affine maps,
// bends with bumps, and mirrors; each re-meshed so that no vertex corresponds. The truth of
// each transferred landmark is the warp of the atlas's.

#include "known_truth_cases.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/statistics.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/pipeline/landmark_transfer.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>

namespace osteoscale {
namespace {

using namespace osteoscale::testing;
const std::string kSpecimens = OSTEOSCALE_SPECIMENS;

enum class Case { Turned, Affine, BendWithBumps, Mirror };

const char* caseName(Case c) {
  switch (c) {
    case Case::Turned: return "turned similarity";
    case Case::Affine: return "affine";
    case Case::BendWithBumps: return "bend+bumps";
    case Case::Mirror: return "mirror";
  }
  return "";
}

/// A warp of @p c: the project's known-truth warps, with the similarity turned by up to
/// 180 degrees about any axis and scaled 0.7-1.4x, and the mirror a reflection of it.
Warp warpOf(const AtlasBone& bone, Case c, std::mt19937_64& rng) {
  const WarpKind kind = c == Case::Affine ? WarpKind::Affine : c == Case::BendWithBumps ? WarpKind::BendWithBumps
                                                                                          : WarpKind::Similarity;
  Warp warp = drawWarp(bone, kind, rng);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double angle = M_PI * unit(rng);
  const double scale = 0.7 + 0.7 * unit(rng);
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(angle, randomRotation(rng).col(0)).toRotationMatrix();
  warp.linear = turn * warp.linear / std::cbrt(std::abs(warp.linear.determinant())) * scale;
  warp.translation = Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * 400.0;
  if (c == Case::Mirror) warp.linear = warp.linear * Eigen::Vector3d(1, 1, -1).asDiagonal();
  return warp;
}

/// The subject of @p warp, wound outwards again after a mirror.
TriangleMesh subjectOf(const AtlasBone& bone, const Warp& warp, std::mt19937_64& rng) {
  TriangleMesh subject = warpedSubject(bone.mesh, warp, rng);
  if (warp.linear.determinant() < 0.0) subject.faces.row(1).swap(subject.faces.row(2));
  return subject;
}

struct TransferOutcome {
  std::vector<double> errors;  ///< |transferred - true|, mm
  std::vector<double> ratios;  ///< error / predicted
};

TEST(LandmarkTransfer, PlacesTheAtlasLandmarksOnKnownWarpsWithTheirPredictedErrors) {
  std::mt19937_64 rng(33);
  TransferOutcome all;
  for (const char* file : {"vhf-right/tibia_r.derive.toml", "vhf-right/femur_r.derive.toml"}) {
    const AtlasBone bone = readAtlasBone(kSpecimens, file);
    const LandmarkSet atlas = atlasLandmarks(bone);
    const Eigen::Matrix3Xd normals = vertexNormals(bone.mesh);
    for (Case c : {Case::Turned, Case::Affine, Case::BendWithBumps, Case::Mirror}) {
      for (int draw = 0; draw < 2; ++draw) {
        const Warp warp = warpOf(bone, c, rng);
        const TriangleMesh subject = subjectOf(bone, warp, rng);
        LandmarkTransferRequest request;
        request.atlas_mesh = &bone.mesh;
        request.atlas_landmarks = &atlas;
        request.subject_mesh = &subject;
        request.reflection = ReflectionMode::Allow;
        const LandmarkTransfer transfer = transferLandmarks(request);
        EXPECT_EQ(transfer.mirrored, c == Case::Mirror) << file << " " << caseName(c) << " " << draw;
        ASSERT_EQ(transfer.landmarks.size(), atlas.landmarks.size());
        std::vector<double> errors;
        for (const TransferredLandmark& t : transfer.landmarks) {
          Eigen::Index nearest = 0;
          (bone.mesh.vertices.colwise() - t.atlas).colwise().squaredNorm().minCoeff(&nearest);
          const double error = (t.position - warp(t.atlas, normals.col(nearest))).norm();
          errors.push_back(error);
          all.errors.push_back(error);
          all.ratios.push_back(error / t.error.value);
        }
        std::printf("%s %-17s draw %d: median %.2f mm, max %.2f mm, decisiveness %.1f\n", file, caseName(c), draw,
                    median(errors), *std::max_element(errors.begin(), errors.end()),
                    transfer.alignment.decisiveness());
      }
    }
  }
  std::vector<double> sorted = all.errors;
  std::sort(sorted.begin(), sorted.end());
  const double p95 = sorted[static_cast<std::size_t>(0.95 * static_cast<double>(sorted.size() - 1))];
  EXPECT_LE(median(all.errors), 1.5);
  EXPECT_LE(p95, 4.0);
  EXPECT_GE(median(all.ratios), 0.5);
  EXPECT_LE(median(all.ratios), 2.0);
  std::printf("all: median %.2f mm, p95 %.2f mm, median true/predicted %.2f\n", median(all.errors), p95,
              median(all.ratios));
}

TEST(LandmarkTransfer, ANonDecisiveAlignmentWidensEveryBarByWhereTheRunnerUpPutsIt) {
  // gait2392's 145-vertex tibia onto the VHF right tibia: the surfaces cannot tell a pose
  // from one turned about the shaft (runner-up within 1.04x), so each bar includes how far
  // apart the two put the landmark, and the transfer says so.
  const TriangleMesh atlas = readMesh(kSpecimens + "/gait2392-right/tibia_r.vtp");
  const TriangleMesh subject = readMesh(kSpecimens + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl");
  const LandmarkSet landmarks = readLandmarks(kSpecimens + "/gait2392-right/tibia_r.landmarks.csv");
  LandmarkTransferRequest request;
  request.atlas_mesh = &atlas;
  request.atlas_landmarks = &landmarks;
  request.subject_mesh = &subject;
  const LandmarkTransfer transfer = transferLandmarks(request);
  ASSERT_FALSE(transfer.alignment.decisive);
  ASSERT_FALSE(transfer.warnings.empty());
  EXPECT_NE(transfer.warnings.back().find("not decisive"), std::string::npos) << transfer.warnings.back();
  for (const TransferredLandmark& t : transfer.landmarks) {
    const double apart = (transfer.alignment.runner_up.apply(t.atlas) - transfer.alignment.transform.apply(t.atlas)).norm();
    EXPECT_GE(t.error.value, apart) << t.name;
    EXPECT_GT(t.error.value, 5.0) << t.name;
  }
}

}  // namespace
}  // namespace osteoscale
