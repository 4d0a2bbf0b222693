// Landmark transfer and global alignment against known truth (docs/registration.md,
// "Landmark transfer"): bundled CT bones under warps with no landmark to start from:
// similarities turned by up to 180 degrees, scaled 0.7-1.4x and moved anywhere, affine maps,
// bends with bumps, and mirrors; each re-meshed so that no vertex corresponds. The truth of
// each transferred landmark is the warp of the atlas's.

#include "known_truth_cases.h"
#include "mesh_shapes.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/statistics.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/pipeline/fit_bone.h"
#include "osteoscale/registration/landmark_transfer.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstdlib>
#include <iostream>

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
  warp.translation = testing::draw3(unit, rng) * 400.0;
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

/// Every case of @p bone (two draws of each warp) transferred, into @p all.
void addTransferOutcomes(const AtlasBone& bone, std::mt19937_64& rng, TransferOutcome& all) {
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
      EXPECT_EQ(transfer.mirrored, c == Case::Mirror) << bone.name << " " << caseName(c) << " " << draw;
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
      std::printf("%s %-17s draw %d: median %.2f mm, max %.2f mm, decisiveness %.1f\n", bone.name.c_str(), caseName(c),
                  draw, median(errors), *std::max_element(errors.begin(), errors.end()),
                  transfer.alignment.decisiveness());
    }
  }
}

/// The goals over all the cases: median <= 1.5 mm, p95 <= 4 mm, median true /
/// predicted in [0.5, 2].
void expectTransferGoals(const TransferOutcome& all) {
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

TEST(LandmarkTransfer, PlacesTheAtlasLandmarksOnKnownWarpsWithTheirPredictedErrors) {
  std::mt19937_64 rng(33);
  TransferOutcome all;
  for (const char* file : {"vhf-right/tibia_r.derive.toml", "vhf-right/femur_r.derive.toml"}) {
    addTransferOutcomes(readAtlasBone(kSpecimens, file), rng, all);
  }
  expectTransferGoals(all);
}

TEST(LandmarkTransfer, FindsTheDiscShapedPatellaUnderKnownWarps) {
  // The VHF patella is a disc (principal radii 6.5, 11.7 and 11.7 mm): its start poses turn
  // about its short axis. Turned about its in-plane "long" axis instead, as for a shaft,
  // the affine and bent draws took a pose 20-40 mm wrong (p95 30 mm, 13 of 80 landmarks
  // beyond 2.5 times their bars). Where the surfaces cannot decide the pose, the bars
  // include how far apart the poses put each landmark and are wide; where they just can
  // (decisiveness 1.5), the pose may still be 2-3 mm off, and 6 of the 80 lie beyond 2.5
  // times their bars (docs/registration.md).
  std::mt19937_64 rng(35);
  TransferOutcome patella;
  addTransferOutcomes(readUnruledBone(kSpecimens + "/vhf-right/VHF_Right_Bone_Patella_smooth.stl", LengthUnit::Millimetre),
                      rng, patella);
  std::vector<double> sorted = patella.errors;
  std::sort(sorted.begin(), sorted.end());
  const double p95 = sorted[static_cast<std::size_t>(0.95 * static_cast<double>(sorted.size() - 1))];
  EXPECT_LE(median(patella.errors), 2.0);
  EXPECT_LE(p95, 8.0);
  const auto beyond = std::count_if(patella.ratios.begin(), patella.ratios.end(), [](double r) { return r > 2.5; });
  EXPECT_LE(static_cast<double>(beyond), 0.1 * static_cast<double>(patella.ratios.size()));
  std::printf("patella: median %.2f mm, p95 %.2f mm, median true/predicted %.2f, %ld beyond 2.5x\n",
              median(patella.errors), p95, median(patella.ratios), static_cast<long>(beyond));
}

/// The same on bones the repository does not hold (OSTEOSCALE_EXTERNAL_BONES="PATH:UNIT;...",
/// as for MapErrorCalibration; docs/registration.md gives the figures). Their landmarks are
/// 10 spread vertices. Run with --gtest_also_run_disabled_tests --gtest_filter='*External*'.
TEST(LandmarkTransfer, DISABLED_PlacesLandmarksOnExternalBones) {
  const char* list = std::getenv("OSTEOSCALE_EXTERNAL_BONES");
  if (list == nullptr) GTEST_SKIP() << "OSTEOSCALE_EXTERNAL_BONES is not set";
  std::mt19937_64 rng(35);
  TransferOutcome all;
  const std::string text = list;
  for (std::size_t start = 0; start < text.size();) {
    std::size_t end = text.find(';', start);
    if (end == std::string::npos) end = text.size();
    const std::string entry = text.substr(start, end - start);
    const std::size_t colon = entry.rfind(':');
    addTransferOutcomes(readUnruledBone(entry.substr(0, colon), parseLengthUnit(entry.substr(colon + 1))), rng, all);
    start = end + 1;
  }
  expectTransferGoals(all);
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
  EXPECT_NE(transfer.warnings.back().message.find("not decisive"), std::string::npos) << transfer.warnings.back().message;
  EXPECT_EQ(transfer.warnings.back().code, "alignment.not_decisive");
  for (const TransferredLandmark& t : transfer.landmarks) {
    const double apart = (transfer.alignment.runner_up.apply(t.atlas) - transfer.alignment.transform.apply(t.atlas)).norm();
    EXPECT_GE(t.error.value, apart) << t.name;
    EXPECT_GT(t.error.value, 5.0) << t.name;
  }
}

/// A disc-shaped bone with a patella's principal radii (6.5, 11.7 and 11.7 mm): an
/// icosphere squashed, with three bumps of different heights that fix its pose but not its
/// principal axes in the disc's plane, which are equal.
TriangleMesh lumpyDisc() {
  TriangleMesh disc = makeSphere(1.0, 4);
  // Three equal bumps around the rim, 120 degrees apart, leave the disc's in-plane second
  // moments equal; a fourth on one face, near the rim, tells the three apart.
  const std::array<Eigen::Vector3d, 4> bumps = {Eigen::Vector3d(0.0, 1.0, 0.0), Eigen::Vector3d(0.0, -0.5, 0.866),
                                                Eigen::Vector3d(0.0, -0.5, -0.866), Eigen::Vector3d(0.8, 0.6, 0.0)};
  const std::array<double, 4> heights = {0.3, 0.3, 0.3, 0.2};
  for (Eigen::Index v = 0; v < disc.vertexCount(); ++v) {
    const Eigen::Vector3d u = disc.vertices.col(v).normalized();
    double gain = 1.0;
    for (std::size_t k = 0; k < bumps.size(); ++k) {
      gain += heights[k] * std::exp(-(u - bumps[k].normalized()).squaredNorm() / 0.15);
    }
    disc.vertices.col(v) = (gain * u).cwiseProduct(Eigen::Vector3d(6.5, 11.7, 11.7));
  }
  disc.origin = "lumpy disc";
  return disc;
}

TEST(GlobalAlignment, FindsADiscTurnedInItsOwnPlane) {
  // A disc turned in its own plane, whose in-plane second moments are equal: each subject
  // is the disc re-meshed, turned in its plane, then turned anywhere, scaled 1.2x and moved.
  const TriangleMesh atlas = lumpyDisc();
  std::mt19937_64 rng(33);
  for (const double degrees : {40.0, 90.0, 130.0}) {
    Warp warp;
    warp.linear = 1.2 * randomRotation(rng) * Eigen::AngleAxisd(degrees * M_PI / 180.0, Eigen::Vector3d::UnitX());
    warp.translation = Eigen::Vector3d(120.0, -40.0, 300.0);
    const TriangleMesh subject = warpedSubject(atlas, warp, rng);
    const GlobalAlignment alignment = alignGlobally(atlas, subject, ReflectionMode::Forbid);
    // The truth's best similarity: what the alignment should find.
    const Eigen::Matrix3Xd truth = (warp.linear * atlas.vertices).colwise() + warp.translation;
    const SimilarityTransform best =
        fitSimilarity(atlas.vertices, truth, Eigen::VectorXd::Ones(atlas.vertexCount())).transform;
    const double mean_error = (alignment.transform.apply(atlas.vertices) - best.apply(atlas.vertices)).colwise().norm().mean();
    EXPECT_LT(mean_error, 0.5) << "turned " << degrees << " degrees in its plane";
    std::cout << degrees << " degrees: " << mean_error << " mm from the truth's best similarity, decisiveness "
              << alignment.decisiveness() << "\n";
  }
}

TEST(GlobalAlignment, RefusesABoneOfAnotherShapeNamingBothShapes) {
  // gait2392's fibula is 0.05 of its length across, the VHF tibia 0.11: no similarity
  // makes one the other, and the refusal names both shapes before any pose is tried.
  const TriangleMesh fibula = readMesh(kSpecimens + "/gait2392-right/fibula.vtp", LengthUnit::Metre);
  const TriangleMesh tibia = readMesh(kSpecimens + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl");
  for (const auto& [atlas, subject] : {std::pair{&fibula, &tibia}, std::pair{&tibia, &fibula}}) {
    try {
      alignGlobally(*atlas, *subject, ReflectionMode::Allow);
      ADD_FAILURE() << atlas->origin << " onto " << subject->origin << " was aligned";
    } catch (const InvalidArgumentError& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find("is not shaped like"), std::string::npos) << message;
      EXPECT_NE(message.find("0.108"), std::string::npos) << message;  // the tibia's shortest radius over its longest
      EXPECT_NE(message.find("same bone as the atlas"), std::string::npos) << message;
    }
  }
}

TEST(GlobalAlignment, WarnsThatALongBoneLaidOnAnotherMayBeAnotherKind) {
  // The VHF tibia onto the femur of the same body: both 0.11 of their length across, so
  // the shape check passes, but no pose is preferred (runner-up within 1.05x) and the best
  // leaves 5.6 mm, 1.3 % of the femur's extent. Her right tibia onto her left leaves
  // 0.84 mm and is decisive: no warning.
  const TriangleMesh tibia = readMesh(kSpecimens + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl");
  const TriangleMesh femur = readMesh(kSpecimens + "/vhf-right/FemurR.stl", LengthUnit::Metre);
  const GlobalAlignment on_femur = alignGlobally(tibia, femur, ReflectionMode::Allow);
  EXPECT_FALSE(on_femur.decisive);
  ASSERT_EQ(on_femur.warnings.size(), 2u);
  EXPECT_NE(on_femur.warnings[1].message.find("a bone of another kind"), std::string::npos) << on_femur.warnings[1].message;
  EXPECT_EQ(on_femur.warnings[1].code, "alignment.loose_overlap");
  EXPECT_EQ(on_femur.warnings[1].severity, Severity::High);
  const TriangleMesh left = readMesh(kSpecimens + "/vhf-left/VHF_Left_Bone_Tibia_smooth.stl");
  const GlobalAlignment on_left = alignGlobally(tibia, left, ReflectionMode::Allow);
  EXPECT_TRUE(on_left.decisive);
  EXPECT_TRUE(on_left.warnings.empty()) << on_left.warnings.front().message;
  EXPECT_LT(on_left.after.mean, 0.25 * on_femur.after.mean);
}

/// The VHF left tibia with a femur above it as a second shell, as a knee CT's segmented
/// STL holds them.
TriangleMesh tibiaWithFemur() {
  const TriangleMesh tibia = readMesh(kSpecimens + "/vhf-left/VHF_Left_Bone_Tibia_smooth.stl");
  TriangleMesh femur = readMesh(kSpecimens + "/vhf-right/FemurR.stl", LengthUnit::Metre);
  const Eigen::Vector3d offset = tibia.vertices.rowwise().mean() - femur.vertices.rowwise().mean() +
                                 Eigen::Vector3d(0.0, 0.0, 420.0);  // above the tibia (+z superior)
  femur.vertices.colwise() += offset;
  TriangleMesh both = mergeMeshes({tibia, femur});
  both.origin = "tibia and femur";
  return both;
}

TEST(MeshShells, TransferAndRefinementUseTheShellTheAtlasBoneIs) {
  const TriangleMesh both = tibiaWithFemur();
  ASSERT_EQ(meshShells(both).size(), 2u);
  const TriangleMesh tibia = meshShells(both).front();
  const TriangleMesh atlas = readMesh(kSpecimens + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl");
  const LandmarkSet landmarks = readLandmarks(kSpecimens + "/vhf-right/tibia_r.landmarks.csv");
  LandmarkTransferRequest request;
  request.atlas_mesh = &atlas;
  request.atlas_landmarks = &landmarks;
  request.reflection = ReflectionMode::Allow;
  request.subject_mesh = &tibia;
  const LandmarkTransfer alone = transferLandmarks(request);
  request.subject_mesh = &both;
  const LandmarkTransfer onto_both = transferLandmarks(request);
  ASSERT_TRUE(onto_both.shell);
  EXPECT_EQ(onto_both.shell->faceCount(), tibia.faceCount());
  ASSERT_EQ(onto_both.notes.size(), 1u);
  EXPECT_NE(onto_both.notes[0].find("shell 1 of 2"), std::string::npos) << onto_both.notes[0];
  for (std::size_t k = 0; k < alone.landmarks.size(); ++k) {
    EXPECT_LT((onto_both.landmarks[k].position - alone.landmarks[k].position).norm(), 1e-6) << alone.landmarks[k].name;
  }
  // A landmark-started refinement onto both shells: the specimen lies on the tibia's.
  const LandmarkPairs pairs = matchLandmarks(landmarks, alone.landmarkSet("transferred"));
  BoneFitRequest fit;
  fit.fit.reflection = ReflectionMode::Allow;
  fit.refine_surface = true;
  fit.source_mesh = &atlas;
  fit.target_mesh = &both;
  const BoneFit bone = fitBone(pairs, fit);
  ASSERT_TRUE(bone.target_shell);
  EXPECT_EQ(bone.target_shell->faceCount(), tibia.faceCount());
  EXPECT_NE(boneFitText(bone, "").find("the fit uses shell 1"), std::string::npos);
  EXPECT_LT(bone.refinement->after.mean, 1.0);  // against the tibia's shell alone; the femur would add to it
}

}  // namespace
}  // namespace osteoscale
