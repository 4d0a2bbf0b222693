// The bundled specimens: their meshes are what the provenance says, their landmark
// files are exactly what the rules derive, and the fits between them behave.

#include "osteoscale/crossval/crossval.h"
#include "osteoscale/fit/fit.h"
#include "osteoscale/meshio/landmark_rules.h"
#include "osteoscale/meshio/mesh_io.h"

#include <gtest/gtest.h>

#include "test_support.h"

#include <algorithm>
#include <fstream>
#include <string>
#include <vector>

namespace osteoscale {
namespace {

const std::string kSpecimens = OSTEOSCALE_SPECIMENS;

/// A derivation of the bundled gait2392 tibia with the given [frame] lines (and more keys).
std::string writeDerivation(const std::string& name, const std::string& frame, const std::string& more = "") {
  const std::string path = ::testing::TempDir() + "/" + name + ".derive.toml";
  std::ofstream(path) << "mesh = \"" << kSpecimens << "/gait2392-right/tibia_r.vtp\"\nmesh_units = \"m\"\n"
                      << "rules = \"" << kSpecimens << "/rules/tibia.toml\"\noutput = \"out.csv\"\n"
                      << more << "\n[frame]\n" << frame;
  return path;
}

TEST(DerivationFrame, AxesThatAreNotOrthogonalAreRefusedNamingThem) {
  // anterior = superior used to be accepted, and the landmarks landed on the fibula.
  EXPECT_THROW_WITH(readLandmarkDerivation(writeDerivation("same", "anterior = [0, 1, 0]\nsuperior = [0, 1, 0]\nlateral = [0, 0, 1]\n")),
                    ParseError, "[frame] 'anterior' and 'superior' are 0.0 degrees apart, not 90");
  EXPECT_THROW_WITH(readLandmarkDerivation(writeDerivation("tilted", "anterior = [1, 0, 0]\nsuperior = [0, 1, 0]\nlateral = [0.1, 0, 1]\n")),
                    ParseError, "[frame] 'anterior' and 'lateral' are 84.3 degrees apart, not 90");
  // Half a degree is the tolerance: 0.3 degrees passes.
  EXPECT_NO_THROW(readLandmarkDerivation(writeDerivation("nearly", "anterior = [1, 0, 0]\nsuperior = [0, 1, 0]\nlateral = [0.005, 0, 1]\n")));
}

TEST(DerivationFrame, ALateralOfTheWrongSignForTheStatedSideIsRefused) {
  const std::string right = "anterior = [1, 0, 0]\nsuperior = [0, 1, 0]\nlateral = [0, 0, 1]\n";
  const std::string left = "anterior = [1, 0, 0]\nsuperior = [0, 1, 0]\nlateral = [0, 0, -1]\n";
  EXPECT_EQ(readLandmarkDerivation(writeDerivation("right", right, "side = \"right\"")).frame.side(), "right");
  EXPECT_THROW_WITH(readLandmarkDerivation(writeDerivation("wrong", left, "side = \"right\"")), ParseError,
                    "[frame] lateral = [0, 0, -1] makes the frame of a left bone, but side = \"right\": for a right "
                    "bone lateral is anterior x superior, [0, 0, 1]");
  // Without a side the frame's handedness says which bone it is.
  EXPECT_EQ(readLandmarkDerivation(writeDerivation("unsided", left)).frame.side(), "left");
}

TEST(DerivationFrame, EachBundledFrameIsItsBonesSide) {
  for (const auto& [file, side] : {std::pair{"gait2392-right/tibia_r.derive.toml", "right"},
                                   std::pair{"gait2392-right/femur_r.derive.toml", "right"},
                                   std::pair{"vhf-right/tibia_r.derive.toml", "right"},
                                   std::pair{"vhf-right/femur_r.derive.toml", "right"},
                                   std::pair{"vhf-left/tibia_l.derive.toml", "left"}}) {
    EXPECT_EQ(readLandmarkDerivation(kSpecimens + "/" + file).frame.side(), side) << file;
  }
}

class Derivation : public ::testing::TestWithParam<const char*> {};

TEST_P(Derivation, CommittedLandmarksAreWhatTheRulesDerive) {
  const LandmarkDerivation d = readLandmarkDerivation(kSpecimens + "/" + GetParam());
  const TriangleMesh mesh = readMesh(d.mesh, d.mesh_unit);
  const LandmarkSet derived = deriveLandmarks(mesh, derivationFrame(d, mesh), readLandmarkRules(d.rules));
  const LandmarkSet committed = readLandmarks(d.output, std::nullopt, d.output_unit);
  ASSERT_EQ(derived.landmarks.size(), committed.landmarks.size());
  ASSERT_GE(committed.landmarks.size(), 6u);
  for (std::size_t i = 0; i < derived.landmarks.size(); ++i) {
    EXPECT_EQ(derived.landmarks[i].name, committed.landmarks[i].name);
    // Written with 17 significant digits: the round trip is exact to rounding.
    EXPECT_LT((derived.landmarks[i].position - committed.landmarks[i].position).norm(), 1e-9)
        << derived.landmarks[i].name;
    EXPECT_EQ(derived.landmarks[i].extra, committed.landmarks[i].extra) << derived.landmarks[i].name;
  }
  // Extreme rules pick vertices, so those landmarks lie on the surface.
  const auto distances = landmarkSurfaceDistances(mesh, committed, 1e-6);
  for (std::size_t i = 0; i < distances.size(); ++i) {
    if (committed.landmarks[i].extra.at(1).second.rfind("extreme", 0) == 0) {
      EXPECT_LT(distances[i].distance, 1e-6) << distances[i].name;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Specimens, Derivation,
                         ::testing::Values("gait2392-right/tibia_r.derive.toml", "gait2392-right/femur_r.derive.toml",
                                           "vhf-left/tibia_l.derive.toml", "vhf-right/tibia_r.derive.toml",
                                           "vhf-right/femur_r.derive.toml"));

TEST(Specimens, MeshesMatchTheirProvenance) {
  struct Expected {
    const char* path;
    LengthUnit unit;
    Eigen::Index vertices, faces;
  };
  for (const Expected& e : {Expected{"gait2392-right/tibia_r.vtp", LengthUnit::Metre, 145, 286},
                            Expected{"gait2392-right/femur_r.vtp", LengthUnit::Metre, 456, 908},
                            Expected{"gait2392-right/fibula.vtp", LengthUnit::Metre, 122, 240},
                            Expected{"vhf-left/VHF_Left_Bone_Tibia_smooth.stl", LengthUnit::Millimetre, 29730, 59456},
                            Expected{"vhf-right/VHF_Right_Bone_Tibia_smooth.stl", LengthUnit::Millimetre, 30183, 60362},
                            Expected{"vhf-right/FemurR.stl", LengthUnit::Metre, 7349, 14694}}) {
    const TriangleMesh mesh = readMesh(kSpecimens + "/" + e.path, e.unit);
    const MeshDiagnostics d = diagnoseMesh(mesh);
    EXPECT_EQ(d.vertices, e.vertices) << e.path;
    EXPECT_EQ(d.faces, e.faces) << e.path;
    EXPECT_TRUE(d.closed()) << e.path;
    EXPECT_GT(d.signed_volume, 0.0) << e.path;  // outward normals
  }
}

FitResult fitTibia(const char* target_file, ReflectionMode reflection) {
  const LandmarkSet source = readLandmarks(kSpecimens + "/gait2392-right/tibia_r.landmarks.csv");
  const LandmarkSet target = readLandmarks(kSpecimens + "/" + target_file);
  FitOptions options;
  options.reflection = reflection;
  return fitSimilarity(matchLandmarks(source, target), options);
}

// The real mirror case: a right atlas tibia onto a left subject tibia.
TEST(Specimens, AllowPicksTheMirrorForTheLeftTibiaAndNotForTheRight) {
  const FitResult left = fitTibia("vhf-left/tibia_l.landmarks.csv", ReflectionMode::Allow);
  ASSERT_TRUE(left.handedness.has_value());
  EXPECT_TRUE(left.handedness->mirror_chosen);
  EXPECT_NEAR(left.transform.determinant(), -1.0, 1e-12);
  EXPECT_NEAR(left.rms, 12.03, 0.01);  // mm, the figure in the README
  EXPECT_GT(left.handedness->proper_rms, 2.0 * left.rms);
  EXPECT_NEAR(left.transform.scale, 0.884, 0.001);  // the VHF tibia is 335 mm long, gait2392's 387 mm

  const FitResult right = fitTibia("vhf-right/tibia_r.landmarks.csv", ReflectionMode::Allow);
  EXPECT_FALSE(right.handedness->mirror_chosen);
  EXPECT_NEAR(right.transform.determinant(), 1.0, 1e-12);
  EXPECT_NEAR(right.rms, 10.77, 0.01);
}

// On every real pair of bones bundled, at most 10 % of the unflagged folds exceed 2.5 x
// their predicted error: a tail that a too-narrow bar would fail. The median of distance /
// predicted error is not checked: with 8 folds, each predicted from the other folds'
// distances, it is at least 0.888 whatever the data
// (PredictedError.TheMedianRatioOfEightFoldsIsAnIdentityNotACheck), so no bound on it
// could fail from below. Calibration against known truth is the issue of the error bar.
TEST(Specimens, PredictedErrorsHoldOnTheRealPairs) {
  struct Pair {
    const char* source;
    const char* target;
    MirrorPlane plane;
  };
  const Pair pairs[] = {{"gait2392-right/tibia_r.landmarks.csv", "vhf-left/tibia_l.landmarks.csv", MirrorPlane::Z},
                        {"gait2392-right/tibia_r.landmarks.csv", "vhf-right/tibia_r.landmarks.csv", MirrorPlane::Z},
                        {"gait2392-right/femur_r.landmarks.csv", "vhf-right/femur_r.landmarks.csv", MirrorPlane::Z},
                        {"vhf-right/tibia_r.landmarks.csv", "vhf-left/tibia_l.landmarks.csv", MirrorPlane::X}};
  for (const Pair& p : pairs) {
    const std::string specimens = OSTEOSCALE_SPECIMENS;
    CrossValidationOptions options;
    options.fit.reflection = ReflectionMode::Allow;
    options.fit.mirror_plane = p.plane;
    const CrossValidationResult cv = leaveOneOut(
        matchLandmarks(readLandmarks(specimens + "/" + p.source), readLandmarks(specimens + "/" + p.target)), options);
    int unflagged = 0, over = 0;
    for (const CrossValidationFold& f : cv.folds) {
      ASSERT_FALSE(f.degenerate);
      if (!f.flagged) {
        ++unflagged;
        over += f.distance / f.predicted_error > 2.5;
      }
    }
    EXPECT_LE(over, unflagged / 10) << p.source << " -> " << p.target;
  }
}

}  // namespace
}  // namespace osteoscale
