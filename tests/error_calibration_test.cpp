// The predicted error at mapped points against known truth (docs/math.md, "The error of
// the map at a mapped point"): three bundled CT bones, each under similarity, affine and
// bend-plus-bump warps, re-meshed, with landmarks picked by the project's rules and 1.5 mm
// of picking noise on the subject's; every fit kind a user can ask for. The truth of each
// of 60 atlas surface points is the warp of it, which no estimator sees.

#include "known_truth_cases.h"

#include "osteoscale/core/statistics.h"
#include "osteoscale/pipeline/fit_bone.h"
#include "osteoscale/report/report.h"
#include "osteoscale/scaling/scaling.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <functional>

namespace osteoscale {
namespace {

using namespace osteoscale::testing;
const std::string kSpecimens = OSTEOSCALE_SPECIMENS;

/// How a user fits: the model asked for, with surface refinement or not, and whether the
/// meshes are given at all (without them only the landmarks speak of the map's error).
struct FitKind {
  const char* name;
  std::optional<ModelKind> model;
  bool refine;
  bool meshes;
};

const FitKind kFitKinds[] = {
    {"similarity", ModelKind::Similarity, false, true},     {"affine", ModelKind::Affine, false, true},
    {"tps", ModelKind::Tps, false, true},                   {"auto", std::nullopt, false, true},
    {"refined-similarity", ModelKind::Similarity, true, true}, {"tps-surface", ModelKind::TpsSurface, true, true},
    {"similarity-no-meshes", ModelKind::Similarity, false, false}, {"tps-no-meshes", ModelKind::Tps, false, false},
};

void PrintTo(const FitKind& kind, std::ostream* out) { *out << kind.name; }

/// One mapped atlas point: its true error and what each estimator predicts.
struct PointOutcome {
  double truth = 0.0;
  double predicted = 0.0;           ///< BoneMapping::mapError(), the estimator under test
  double landmark_fle_floor = 0.0;  ///< the estimator this replaced: error_fle sqrt(1 + (TRE/FLE)^2)
};

/// Every known-truth case of @p bone fitted as @p kind asks: two draws of each warp.
void addOutcomes(const AtlasBone& bone, const FitKind& kind, std::mt19937_64& rng, std::vector<PointOutcome>& outcomes) {
  const LandmarkSet atlas_landmarks = atlasLandmarks(bone);
  const std::vector<Eigen::Index> points = spreadVertices(bone.mesh, 60);
  const Eigen::Matrix3Xd normals = vertexNormals(bone.mesh);
  for (WarpKind warp_kind : {WarpKind::Similarity, WarpKind::Affine, WarpKind::BendWithBumps}) {
    for (int draw = 0; draw < 2; ++draw) {
      const Warp warp = drawWarp(bone, warp_kind, rng);
      const TriangleMesh subject = warpedSubject(bone.mesh, warp, rng);
      const LandmarkSet picked = subjectLandmarks(bone, atlas_landmarks, warp, subject);
      const LandmarkPairs pairs = matchLandmarks(atlas_landmarks, addNoise(picked, 1.5 / std::sqrt(3.0), rng()));
      BoneFitRequest request;
      request.model = kind.model;
      request.refine_surface = kind.refine;
      if (kind.meshes) request.source_mesh = &bone.mesh, request.target_mesh = &subject;
      const BoneMapping mapping = boneMapping(fitBone(pairs, request));
      for (const Eigen::Index v : points) {
        const Eigen::Vector3d x = bone.mesh.vertices.col(v);
        PointOutcome outcome;
        outcome.truth = (mapping.apply(x) - warp(x, normals.col(v))).norm();
        outcome.predicted = mapping.mapError(x).value;
        outcome.landmark_fle_floor = mapping.error_fle * std::sqrt(1.0 + mapping.treFactor2(x));
        outcomes.push_back(outcome);
      }
    }
  }
}

/// The bundled bones' cases, seeded so that each run is the same.
std::vector<PointOutcome> outcomesOf(const FitKind& kind) {
  const char* bones[] = {"vhf-right/tibia_r.derive.toml", "vhf-left/tibia_l.derive.toml", "vhf-right/femur_r.derive.toml"};
  std::mt19937_64 rng(32);
  std::vector<PointOutcome> outcomes;
  for (const char* file : bones) addOutcomes(readAtlasBone(kSpecimens, file), kind, rng, outcomes);
  return outcomes;
}

/// The three requirements of a calibrated bar, over true / predicted.
struct Calibration {
  double median_ratio = 0.0;
  double optimistic = 0.0;   ///< fraction beyond 2.5x its bar
  double says_nothing = 0.0;  ///< fraction under a third of it
  /// @p wide_limit: the most that may lie under a third of their bar.
  bool holds(double wide_limit = 0.10) const {
    return median_ratio >= 0.67 && median_ratio <= 1.5 && optimistic <= 0.10 && says_nothing <= wide_limit;
  }
};

Calibration calibrationOf(const std::vector<PointOutcome>& outcomes, const std::function<double(const PointOutcome&)>& bar) {
  std::vector<double> ratios;
  for (const PointOutcome& o : outcomes) ratios.push_back(o.truth / bar(o));
  Calibration c;
  c.median_ratio = median(ratios);
  for (double r : ratios) c.optimistic += r > 2.5 ? 1.0 : 0.0, c.says_nothing += r < 1.0 / 3.0 ? 1.0 : 0.0;
  c.optimistic /= static_cast<double>(ratios.size());
  c.says_nothing /= static_cast<double>(ratios.size());
  return c;
}

std::string describe(const Calibration& c) {
  return fmt::format("median true/predicted {:.2f}, {:.0f} % beyond 2.5x, {:.0f} % under 1/3", c.median_ratio,
                     100 * c.optimistic, 100 * c.says_nothing);
}

class MapErrorCalibration : public ::testing::TestWithParam<FitKind> {};

TEST_P(MapErrorCalibration, HoldsOnKnownTruth) {
  const std::vector<PointOutcome> outcomes = outcomesOf(GetParam());
  ASSERT_EQ(outcomes.size(), 3u * 3u * 2u * 60u);
  for (const PointOutcome& o : outcomes) ASSERT_TRUE(std::isfinite(o.predicted) && o.predicted > 0.0);
  const Calibration c = calibrationOf(outcomes, [](const PointOutcome& o) { return o.predicted; });
  // Without meshes the landmarks cannot tell picking error from shape misfit, and the bar
  // is the geometric mean of the two bounds (docs/math.md, "Without meshes"): on this truth
  // 11 % of its points lie under a third of it, so there it is held to 15 %.
  const double wide_limit = GetParam().meshes ? 0.10 : 0.15;
  EXPECT_TRUE(c.holds(wide_limit)) << GetParam().name << ": " << describe(c);
  // The same check refuses the estimators it must: the landmarks' FLE floor that this
  // replaced (3-6x too wide on such truth), and a bar half as wide as this one's.
  const Calibration floor = calibrationOf(outcomes, [](const PointOutcome& o) { return o.landmark_fle_floor; });
  const Calibration half = calibrationOf(outcomes, [](const PointOutcome& o) { return 0.5 * o.predicted; });
  EXPECT_FALSE(half.holds(wide_limit)) << GetParam().name << ", half the bar: " << describe(half);
  EXPECT_FALSE(floor.holds(wide_limit)) << GetParam().name << ", FLE floor: " << describe(floor);
  std::printf("%-22s %s; FLE floor: %s; half: %s\n", GetParam().name, describe(c).c_str(), describe(floor).c_str(),
              describe(half).c_str());
}

/// One refined case of the right tibia under an affine warp.
struct RefinedCase {
  AtlasBone bone;
  TriangleMesh subject;
  LandmarkPairs pairs;
  BoneFitRequest request;
};

RefinedCase refinedCase() {
  RefinedCase c{readAtlasBone(kSpecimens, "vhf-right/tibia_r.derive.toml"), {}, {}, {}};
  std::mt19937_64 rng(7);
  const Warp warp = drawWarp(c.bone, WarpKind::Affine, rng);
  c.subject = warpedSubject(c.bone.mesh, warp, rng);
  c.pairs = matchLandmarks(deriveLandmarks(c.bone.mesh, c.bone.frame, c.bone.rules),
                           deriveLandmarks(c.subject, warpedFrame(c.bone.frame, warp), c.bone.rules));
  c.request.refine_surface = true;
  c.request.model = ModelKind::TpsSurface;
  return c;
}

TEST(MapError, TheFitJsonCarriesItSoThatScaleAgreesWithRun) {
  RefinedCase c = refinedCase();
  c.request.source_mesh = &c.bone.mesh;
  c.request.target_mesh = &c.subject;
  const BoneFit fit = fitBone(c.pairs, c.request);
  const BoneMapping direct = boneMapping(fit);
  const BoneMapping read = parseBoneMapping(formatBoneFitJson(fit, c.request), "fit.json");
  ASSERT_FALSE(read.surface_error.empty());
  EXPECT_TRUE(read.surface_error.tangential_only);
  for (Eigen::Index v = 0; v < c.bone.mesh.vertexCount(); v += 997) {
    const Eigen::Vector3d x = c.bone.mesh.vertices.col(v);
    // The file rounds samples to a micrometre and squared disagreements to 1e-4 mm^2.
    EXPECT_NEAR(read.mapError(x).value, direct.mapError(x).value, 1e-3) << "vertex " << v;
  }
}

TEST(MapError, APointOffTheSurfaceGetsALargerErrorMarkedExtrapolated) {
  RefinedCase c = refinedCase();
  c.request.source_mesh = &c.bone.mesh;
  c.request.target_mesh = &c.subject;
  const BoneMapping mapping = boneMapping(fitBone(c.pairs, c.request));
  const Eigen::Vector3d on = c.bone.mesh.vertices.col(0);
  const Eigen::Vector3d normal = vertexNormals(c.bone.mesh).col(0);
  const MapError at_surface = mapping.mapError(on);
  EXPECT_FALSE(at_surface.extrapolated);
  for (double off : {30.0, 60.0, 120.0}) {
    const MapError away = mapping.mapError(on + off * normal);
    EXPECT_TRUE(away.extrapolated) << off << " mm off";
    EXPECT_GT(away.value, at_surface.value) << off << " mm off";
  }
}

TEST(MapError, WithoutMeshesTheLandmarksBoundItAndGrowBeyondTheirHull) {
  RefinedCase c = refinedCase();
  c.request.refine_surface = false;
  c.request.model = ModelKind::Similarity;
  const BoneMapping mapping = boneMapping(fitBone(c.pairs, c.request));
  EXPECT_EQ(mapping.mapErrorSource(), "landmarks");
  const Eigen::Vector3d centroid = c.pairs.source.rowwise().mean();
  const MapError inside = mapping.mapError(centroid);
  // At the centroid (TRE/FLE)^2 = 1/N: the bar is error_fle N^(-1/4).
  EXPECT_NEAR(inside.value, mapping.error_fle * std::pow(static_cast<double>(c.pairs.source.cols()), -0.25), 1e-9);
  const MapError far = mapping.mapError(centroid + Eigen::Vector3d(0, 0, 2000));
  EXPECT_TRUE(far.extrapolated);
  EXPECT_GT(far.value, mapping.error_fle);
}

/// The median true error at the 60 atlas points of one fit.
double medianTrueError(const AtlasBone& bone, const Warp& warp, const LandmarkPairs& pairs, const TriangleMesh& subject,
                       std::optional<ModelKind> model, bool meshes, std::string* chosen = nullptr) {
  BoneFitRequest request;
  request.model = model;
  if (meshes) request.source_mesh = &bone.mesh, request.target_mesh = &subject;
  const BoneFit fit = fitBone(pairs, request);
  if (chosen != nullptr) *chosen = fit.models ? std::string(modelKindName(fit.models->choice().kind)) : "similarity";
  const BoneMapping mapping = boneMapping(fit);
  const Eigen::Matrix3Xd normals = vertexNormals(bone.mesh);
  std::vector<double> errors;
  for (const Eigen::Index v : spreadVertices(bone.mesh, 60)) {
    errors.push_back((mapping.apply(bone.mesh.vertices.col(v)) - warp(bone.mesh.vertices.col(v), normals.col(v))).norm());
  }
  return median(errors);
}

TEST(ModelChoice, AutoWithMeshesChoosesTheMapTheSurfacesMeasureBest) {
  // On every case, auto with meshes is within 10 % of the best of the similarity, affine
  // and spline maps at the atlas points (true error), and on a similarity truth it costs
  // nothing beside the similarity.
  std::mt19937_64 rng(34);
  double with_surfaces = 0.0, landmarks_only = 0.0, best_sum = 0.0;
  for (const char* file : {"vhf-right/tibia_r.derive.toml", "vhf-right/femur_r.derive.toml"}) {
    const AtlasBone bone = readAtlasBone(kSpecimens, file);
    const LandmarkSet atlas_landmarks = atlasLandmarks(bone);
    for (WarpKind warp_kind : {WarpKind::Similarity, WarpKind::Affine, WarpKind::BendWithBumps}) {
      for (int draw = 0; draw < 2; ++draw) {
        const Warp warp = drawWarp(bone, warp_kind, rng);
        const TriangleMesh subject = warpedSubject(bone.mesh, warp, rng);
        const LandmarkPairs pairs = matchLandmarks(
            atlas_landmarks, addNoise(subjectLandmarks(bone, atlas_landmarks, warp, subject), 1.5 / std::sqrt(3.0), rng()));
        double best = std::numeric_limits<double>::infinity();
        for (ModelKind kind : {ModelKind::Similarity, ModelKind::Affine, ModelKind::Tps}) {
          best = std::min(best, medianTrueError(bone, warp, pairs, subject, kind, true));
        }
        std::string chosen;
        const double automatic = medianTrueError(bone, warp, pairs, subject, std::nullopt, true, &chosen);
        const double without = medianTrueError(bone, warp, pairs, subject, std::nullopt, false);
        EXPECT_LE(automatic, 1.1 * best) << file << " " << warpKindName(warp_kind) << " draw " << draw << ": chose " << chosen;
        if (warp_kind == WarpKind::Similarity) {
          EXPECT_LE(automatic, 1.1 * medianTrueError(bone, warp, pairs, subject, ModelKind::Similarity, true))
              << file << " draw " << draw << ": chose " << chosen;
        }
        with_surfaces += automatic, landmarks_only += without, best_sum += best;
        std::printf("%s %-11s draw %d: auto %s %.2f mm, auto without meshes %.2f, best %.2f\n", file,
                    warpKindName(warp_kind), draw, chosen.c_str(), automatic, without, best);
      }
    }
  }
  // Measured at seed 34: 1.67 mm against 2.01 mm for auto by the landmarks alone, and
  // 1.64 mm for the best map of each case.
  EXPECT_LT(with_surfaces, 0.9 * landmarks_only);
  std::printf("mean of medians: auto %.2f mm, auto without meshes %.2f, best %.2f\n", with_surfaces / 12,
              landmarks_only / 12, best_sum / 12);
}

/// The same check on bones the repository does not hold, named by the environment
/// (OSTEOSCALE_EXTERNAL_BONES="PATH:UNIT;PATH:UNIT"; docs/math.md says which were checked).
/// Their landmarks are 10 spread vertices, since no rules exist for most of them. Run with
/// --gtest_also_run_disabled_tests --gtest_filter='*External*'.
TEST(MapErrorCalibration, DISABLED_HoldsOnExternalBones) {
  const char* list = std::getenv("OSTEOSCALE_EXTERNAL_BONES");
  if (list == nullptr) GTEST_SKIP() << "OSTEOSCALE_EXTERNAL_BONES is not set";
  std::vector<AtlasBone> bones;
  std::string text = list;
  for (std::size_t start = 0; start < text.size();) {
    std::size_t end = text.find(';', start);
    if (end == std::string::npos) end = text.size();
    const std::string entry = text.substr(start, end - start);
    const std::size_t colon = entry.rfind(':');
    bones.push_back(readUnruledBone(entry.substr(0, colon), parseLengthUnit(entry.substr(colon + 1))));
    start = end + 1;
  }
  for (const FitKind& kind : kFitKinds) {
    std::mt19937_64 rng(33);
    std::vector<PointOutcome> outcomes;
    for (const AtlasBone& bone : bones) addOutcomes(bone, kind, rng, outcomes);
    const Calibration c = calibrationOf(outcomes, [](const PointOutcome& o) { return o.predicted; });
    EXPECT_TRUE(c.holds(kind.meshes ? 0.10 : 0.15)) << kind.name << ": " << describe(c);
    std::printf("%-22s %s\n", kind.name, describe(c).c_str());
  }
}

INSTANTIATE_TEST_SUITE_P(EveryFitKind, MapErrorCalibration, ::testing::ValuesIn(kFitKinds),
                         [](const ::testing::TestParamInfo<FitKind>& info) {
                           std::string name = info.param.name;
                           for (char& c : name) c = c == '-' ? '_' : c;
                           return name;
                         });

}  // namespace
}  // namespace osteoscale
