#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/registration/registration.h"
#include "mesh_shapes.h"
#include "test_support.h"

#include "nearest_surface.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace osteoscale {
namespace {

const std::string kSpecimens = OSTEOSCALE_SPECIMENS;

const TriangleMesh& rightTibia() {
  static const TriangleMesh mesh = readMesh(kSpecimens + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl");
  return mesh;
}

const LandmarkSet& rightTibiaLandmarks() {
  static const LandmarkSet set = readLandmarks(kSpecimens + "/vhf-right/tibia_r.landmarks.csv");
  return set;
}

SimilarityTransform knownTransform(bool mirror) {
  SimilarityTransform t;
  t.scale = 1.07;
  t.rotation = Eigen::AngleAxisd(0.35, Eigen::Vector3d(0.3, -0.8, 0.5).normalized()).toRotationMatrix();
  if (mirror) t.rotation = t.rotation * reflectionMatrix(MirrorPlane::X);
  t.translation = Eigen::Vector3d(-120.0, 45.0, 310.0);
  return t;
}

/// The tibia under @p truth, with Gaussian noise of @p sigma mm on every vertex and the
/// faces whose centroid lies in the lowest @p cut fraction of its long (z) extent removed:
/// a scan of a cut shaft.
TriangleMesh subjectOf(const TriangleMesh& specimen, const SimilarityTransform& truth, double sigma, double cut,
                       std::uint64_t seed) {
  TriangleMesh cut_mesh = specimen;
  const double low = specimen.vertices.row(2).minCoeff(), high = specimen.vertices.row(2).maxCoeff();
  const double threshold = low + cut * (high - low);
  Eigen::Index kept = 0;
  for (Eigen::Index f = 0; f < specimen.faceCount(); ++f) {
    double z = 0.0;
    for (int k = 0; k < 3; ++k) z += specimen.vertices(2, specimen.faces(k, f)) / 3.0;
    if (z >= threshold) cut_mesh.faces.col(kept++) = specimen.faces.col(f);
  }
  cut_mesh.faces.conservativeResize(3, kept);
  TriangleMesh subject = transformMesh(cut_mesh, truth);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  for (Eigen::Index v = 0; v < subject.vertexCount(); ++v) {
    subject.vertices.col(v) += testing::draw3(noise, rng);
  }
  subject.origin = "subject";
  return subject;
}

/// The landmark pairs: the specimen's landmarks, and the same under @p truth with
/// @p sigma mm of picking noise.
LandmarkPairs pairsOf(const SimilarityTransform& truth, double sigma, std::uint64_t seed) {
  LandmarkSet target = rightTibiaLandmarks();
  for (Landmark& l : target.landmarks) l.position = truth.apply(l.position);
  target = addNoise(target, sigma, seed);
  return matchLandmarks(rightTibiaLandmarks(), target);
}

double rotationErrorDegrees(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

// A real tibia under a known similarity, 0.2 mm of vertex noise, 30 % of its length cut
// away on the subject side and 3 mm of landmark picking noise: the surfaces recover what
// the landmarks alone cannot. With these seeds the landmark fit is off by 0.74 % in scale
// and 0.77 degrees. The refined fit, with 12,000 pairs of 0.2 mm noise, is off by 0.008 %,
// 0.03 degrees and 0.016 mm at the centroid. Its noise floor, 0.2 mm / sqrt(12,000) over
// the bone's 40 mm radius, is 0.003 degrees. The bounds allow about 5x the errors seen,
// still 10x inside the landmark fit's.
TEST(SurfaceRefinement, RecoversAKnownSimilarityFromANoisyCutScan) {
  const SimilarityTransform truth = knownTransform(false);
  const TriangleMesh subject = subjectOf(rightTibia(), truth, 0.2, 0.3, 7);
  FitOptions options;
  const SurfaceRefinement r = refineBySurface(pairsOf(truth, 3.0, 11), rightTibia(), subject, options);
  EXPECT_LT(r.after.mean, r.before.mean);
  EXPECT_LT(std::abs(r.fit.transform.scale / truth.scale - 1.0), 5e-4);
  EXPECT_LT(rotationErrorDegrees(r.fit.transform.rotation, truth.rotation), 0.15);
  // The translation, measured where it matters: at the bone's centroid.
  const Eigen::Vector3d centre = rightTibia().vertices.rowwise().mean();
  EXPECT_LT((r.fit.transform.apply(centre) - truth.apply(centre)).norm(), 0.1);
  // And better than the landmarks alone, on every count.
  EXPECT_GT(std::abs(r.landmark_fit.transform.scale / truth.scale - 1.0), std::abs(r.fit.transform.scale / truth.scale - 1.0));
  EXPECT_GT((r.landmark_fit.transform.apply(centre) - truth.apply(centre)).norm(),
            (r.fit.transform.apply(centre) - truth.apply(centre)).norm());
}

// Noise-free: the subject is the specimen mesh itself under the truth, so every pair is
// exact at the solution. From a landmark fit 3 mm off (landmark weight 0, so the surfaces
// alone decide), the point-to-plane steps and the point-to-point polish reach the truth
// to round-off (seen: 1e-15 in scale, 1e-13 degrees, 1e-12 mm, in 15 iterations). The
// bounds are 1e4 times that and more, and far below the 1.8 mm the start is off.
TEST(SurfaceRefinement, RecoversAnExactCopyFromAStartMillimetresOff) {
  const SimilarityTransform truth = knownTransform(false);
  const TriangleMesh subject = transformMesh(rightTibia(), truth);
  SurfaceRefinementOptions refine;
  refine.landmark_weight = 0.0;
  const SurfaceRefinement r = refineBySurface(pairsOf(truth, 3.0, 17), rightTibia(), subject, FitOptions{}, refine);
  const Eigen::Vector3d centre = rightTibia().vertices.rowwise().mean();
  EXPECT_GT((r.landmark_fit.transform.apply(centre) - truth.apply(centre)).norm(), 0.5);
  EXPECT_LT(std::abs(r.fit.transform.scale / truth.scale - 1.0), 1e-10);
  EXPECT_LT(rotationErrorDegrees(r.fit.transform.rotation, truth.rotation), 1e-8);
  EXPECT_LT((r.fit.transform.apply(centre) - truth.apply(centre)).norm(), 1e-8);
  EXPECT_LT(r.after.mean, 1e-8);
  EXPECT_TRUE(r.converged);
}

// --rigid: the scale stays exactly 1 through every step, and a rigid truth is recovered
// as the similarity one is (0.2 mm vertex noise, 3 mm landmark noise).
TEST(SurfaceRefinement, RigidKeepsTheScaleAtOneAndRecoversARigidTruth) {
  SimilarityTransform truth = knownTransform(false);
  truth.scale = 1.0;
  const TriangleMesh subject = subjectOf(rightTibia(), truth, 0.2, 0.0, 23);
  FitOptions options;
  options.mode = FitMode::Rigid;
  const SurfaceRefinement r = refineBySurface(pairsOf(truth, 3.0, 29), rightTibia(), subject, options);
  EXPECT_EQ(r.fit.transform.scale, 1.0);
  EXPECT_LT(rotationErrorDegrees(r.fit.transform.rotation, truth.rotation), 0.15);
  const Eigen::Vector3d centre = rightTibia().vertices.rowwise().mean();
  EXPECT_LT((r.fit.transform.apply(centre) - truth.apply(centre)).norm(), 0.1);
  EXPECT_LT(r.after.mean, r.before.mean);
}

TEST(SurfaceRefinement, AKnownMirrorIsRecoveredAndBothHandednessesAreReported) {
  const SimilarityTransform truth = knownTransform(true);
  const TriangleMesh subject = subjectOf(rightTibia(), truth, 0.2, 0.0, 5);
  FitOptions options;
  options.reflection = ReflectionMode::Allow;
  options.mirror_plane = MirrorPlane::X;
  const SurfaceRefinement r = refineBySurface(pairsOf(truth, 2.0, 3), rightTibia(), subject, options);
  EXPECT_TRUE(r.fit.mirrored);
  EXPECT_LT(r.fit.transform.determinant(), 0.0);
  ASSERT_TRUE(r.proper_mean_distance && r.mirror_mean_distance);
  EXPECT_LT(*r.mirror_mean_distance, *r.proper_mean_distance);
  EXPECT_LT(rotationErrorDegrees(r.fit.transform.rotation * reflectionMatrix(MirrorPlane::X),
                                 truth.rotation * reflectionMatrix(MirrorPlane::X)),
            0.15);
  EXPECT_LT(r.after.mean, 0.3);  // the vertex noise, 0.2 mm per axis, and no cut
  // The proper candidate is far worse after the coarse levels and stops there; the kept
  // mirror is exactly what refining the mirror alone gives.
  EXPECT_EQ(r.stopped_coarse, Handedness::Proper);
  options.reflection = ReflectionMode::Force;
  const SurfaceRefinement mirror_only = refineBySurface(pairsOf(truth, 2.0, 3), rightTibia(), subject, options);
  EXPECT_FALSE(mirror_only.stopped_coarse.has_value());
  EXPECT_DOUBLE_EQ(mirror_only.fit.transform.scale, r.fit.transform.scale);
  EXPECT_TRUE(mirror_only.fit.transform.rotation == r.fit.transform.rotation);
  EXPECT_TRUE(mirror_only.fit.transform.translation == r.fit.transform.translation);
  EXPECT_DOUBLE_EQ(mirror_only.after.mean, r.after.mean);
  EXPECT_EQ(mirror_only.iterations, r.iterations);
}

TEST(SurfaceRefinement, ADisplacedLandmarkIsTheOneMarkedInconsistent) {
  const SimilarityTransform truth = knownTransform(false);
  const TriangleMesh subject = subjectOf(rightTibia(), truth, 0.2, 0.0, 9);
  LandmarkPairs pairs = pairsOf(truth, 1.0, 13);
  const std::size_t moved = 3;
  pairs.target.col(static_cast<Eigen::Index>(moved)) += Eigen::Vector3d(15.0, 0.0, 0.0);
  const SurfaceRefinement r = refineBySurface(pairs, rightTibia(), subject, FitOptions{});
  for (std::size_t i = 0; i < r.inconsistent.size(); ++i) {
    EXPECT_EQ(r.inconsistent[i], i == moved) << pairs.names[i] << " " << r.discrepancy[i];
  }
  EXPECT_NEAR(r.discrepancy[moved], 15.0, 1.5);  // the surfaces put it back where it was
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.back().message.find("re-pick it, or give it weight 0"), std::string::npos);
  EXPECT_EQ(r.warnings.back().code, "refinement.landmark_inconsistent");
}

TEST(SurfaceRefinement, NeverRaisesTheSurfaceDistance) {
  // Already exact: nothing to gain, and the result may not be worse than the start.
  const SimilarityTransform truth = knownTransform(false);
  const TriangleMesh subject = transformMesh(rightTibia(), truth);
  const SurfaceRefinement r = refineBySurface(pairsOf(truth, 0.0, 1), rightTibia(), subject, FitOptions{});
  EXPECT_LE(r.after.mean, r.before.mean);
  EXPECT_LT(r.before.mean, 1e-6);
}

TEST(SurfaceRefinement, MeshesThatDoNotOverlapAreAClearError) {
  const SimilarityTransform truth = knownTransform(false);
  TriangleMesh elsewhere = transformMesh(rightTibia(), truth);
  elsewhere.vertices.colwise() += Eigen::Vector3d(0.0, 900.0, 0.0);  // another bone's place
  EXPECT_THROW_WITH(refineBySurface(pairsOf(truth, 0.0, 1), rightTibia(), elsewhere, FitOptions{}),
                    InvalidArgumentError, "the meshes do not overlap after the landmark fit");
  TriangleMesh empty;
  empty.origin = "empty";
  EXPECT_THROW_WITH(refineBySurface(pairsOf(truth, 0.0, 1), rightTibia(), empty, FitOptions{}), InvalidArgumentError,
                    "mesh 'empty' has no faces");
}

TEST(SymmetricSurfaceDistance, ItsClosestPointsAreThoseOfCheckingEveryFace) {
  // The KD-tree's exact closest points against the brute-force twin, on a coarse mesh
  // (gait2392's 286 triangles, long edges) and a dense one, for points on, near and far
  // from them.
  const TriangleMesh coarse = readMesh(kSpecimens + "/gait2392-right/tibia_r.vtp");
  std::mt19937_64 rng(21);
  std::normal_distribution<double> offset(0.0, 8.0);
  for (const TriangleMesh* mesh : {&coarse, &rightTibia()}) {
    const registration_detail::NearestSurface surface(*mesh);
    int fast_path_worse = 0;
    // The hinted search, seeded with the face that answered the previous point: here
    // that point lies anywhere on the bone, the worst seed it can have.
    std::uint32_t hint = registration_detail::NearestSurface::kNoRecord;
    for (int i = 0; i < 300; ++i) {
      const Eigen::Index v = (static_cast<Eigen::Index>(i) * 7919) % mesh->vertexCount();
      const Eigen::Vector3d p = mesh->vertices.col(v) + testing::draw3(offset, rng) +
                                (i % 10 == 0 ? Eigen::Vector3d(200.0, 0.0, 0.0) : Eigen::Vector3d::Zero());
      const double exact = closestSurfacePoint(*mesh, p).distance;
      EXPECT_NEAR((surface.exactClosest(p) - p).norm(), exact, 1e-9) << mesh->origin << " " << i;
      EXPECT_NEAR((surface.exactClosest(p, &hint) - p).norm(), exact, 1e-9) << mesh->origin << " hinted " << i;
      // And seeded with the answer's own face, as for a query made right next to this one.
      EXPECT_NEAR((surface.exactClosest(p, &hint) - p).norm(), exact, 1e-9) << mesh->origin << " rehinted " << i;
      const double fast = (surface.closest(p) - p).norm();
      EXPECT_GE(fast, exact - 1e-9);  // the refinement's own closest points: upper bounds
      fast_path_worse += fast > exact + 1e-9;
    }
    RecordProperty(mesh->origin + " approximate points above exact", fast_path_worse);
  }
}

// Meshes above the limit are measured at every k-th vertex in Z-order: the output says
// how many, and the sample's figures are those of every vertex within the 0.01 mm that
// docs/registration.md promises for the mean (two icospheres 1 mm apart: 163,842 vertices,
// measured at every second, and 40,962, all measured).
TEST(SymmetricSurfaceDistance, AboveTheLimitAnEvenSampleGivesTheMeanOfEveryVertex) {
  const TriangleMesh inner = testing::makeSphere(40.0, 7), outer = testing::makeSphere(41.0, 6);
  ASSERT_GT(inner.vertexCount(), static_cast<Eigen::Index>(kExactDistanceVertices));
  ASSERT_LT(outer.vertexCount(), static_cast<Eigen::Index>(kExactDistanceVertices));
  const SurfaceDistance every = symmetricSurfaceDistance(inner, outer, std::numeric_limits<std::size_t>::max());
  EXPECT_FALSE(every.sampled());
  EXPECT_EQ(every.measured, static_cast<std::size_t>(inner.vertexCount() + outer.vertexCount()));
  const SurfaceDistance sampled = symmetricSurfaceDistance(inner, outer);
  EXPECT_TRUE(sampled.sampled());
  EXPECT_EQ(sampled.vertices, every.measured);
  EXPECT_EQ(sampled.measured, static_cast<std::size_t>((inner.vertexCount() + 1) / 2 + outer.vertexCount()));
  EXPECT_NEAR(every.mean, 1.0, 0.01);  // the spheres' gap, less their faceting
  EXPECT_NEAR(sampled.mean, every.mean, 0.01);
  EXPECT_NEAR(sampled.rms, every.rms, 0.01);
  EXPECT_NEAR(sampled.p95, every.p95, 0.01);
  EXPECT_LE(sampled.max, every.max);  // a sample's largest is one of every vertex's
}

TEST(SymmetricSurfaceDistance, IsZeroForAMeshAndItselfAndSymmetric) {
  const TriangleMesh& a = rightTibia();
  EXPECT_LT(symmetricSurfaceDistance(a, a).max, 1e-9);
  SimilarityTransform shift;
  shift.translation = Eigen::Vector3d(0.5, 0.0, 0.0);
  const TriangleMesh b = transformMesh(a, shift);
  const SurfaceDistance ab = symmetricSurfaceDistance(a, b), ba = symmetricSurfaceDistance(b, a);
  EXPECT_NEAR(ab.mean, ba.mean, 1e-12);
  EXPECT_GT(ab.mean, 0.0);
  EXPECT_LE(ab.max, 0.5 + 1e-9);  // no vertex is farther than the shift from the other surface
}

}  // namespace
}  // namespace osteoscale
