#include "osteoscale/core/atomic_file.h"
#include "osteoscale/opensim/fitted_model.h"
#include "osteoscale/opensim/kinematics.h"
#include "osteoscale/opensim/opensim.h"
#include "test_support.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "osim_support.h"
#include <pugixml.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <sstream>

namespace osteoscale {
namespace {

using testing::gait2392;
using testing::kGait2392;
using testing::kSubject01;

const OsimMuscle& muscleOf(const OsimModel& model, const std::string& name) {
  for (const OsimMuscle& m : model.muscles) {
    if (m.name == name) return m;
  }
  throw std::runtime_error("no muscle " + name);
}

/// A mapping with @p transform and a harmless error model.
BoneMapping mappingOf(const SimilarityTransform& transform) {
  Eigen::Matrix3Xd x = Eigen::Matrix3Xd::Random(3, 8) * 100.0;
  BoneMapping m = BoneMapping::fromFit(fitSimilarity(x, transform.apply(x), Eigen::VectorXd::Ones(8)));
  m.transform = transform;
  m.mirrored = transform.determinant() < 0.0;
  return m;
}

TEST(OsimModel, ReadsBodiesGeometryPathsAndPointTypes) {
  const OsimModel& model = gait2392();
  EXPECT_EQ(model.version, 40000);
  EXPECT_EQ(model.name, "3DGaitModel2392");
  EXPECT_EQ(model.muscles.size(), 92u);
  ASSERT_NE(model.body("tibia_r"), nullptr);
  ASSERT_EQ(model.body("tibia_r")->geometry.size(), 2u);  // several meshes per body
  EXPECT_EQ(model.body("tibia_r")->geometry[0].file, "tibia_r.vtp");
  EXPECT_EQ(model.body("tibia_r")->geometry[1].file, "fibula.vtp");
  EXPECT_EQ(model.body("pelvis")->geometry.size(), 3u);

  const OsimMuscle& semimem = muscleOf(model, "semimem_r");
  ASSERT_EQ(semimem.points.size(), 3u);
  EXPECT_EQ(semimem.points[1].type, "ConditionalPathPoint");
  EXPECT_EQ(semimem.points[1].coordinate, "knee_angle_r");
  EXPECT_DOUBLE_EQ(semimem.points[1].range[0], -0.558505);
  EXPECT_DOUBLE_EQ(semimem.points[1].range[1], 0.174533);

  // The quadriceps insertion moves with the knee; at its default (0) x and y are knots.
  const OsimPathPoint& rect_fem = muscleOf(model, "rect_fem_r").points.back();
  EXPECT_EQ(rect_fem.type, "MovingPathPoint");
  EXPECT_EQ(rect_fem.body, "tibia_r");
  EXPECT_EQ(rect_fem.moving_coordinates[0], "knee_angle_r");
  EXPECT_EQ(rect_fem.moving[0].x.size(), 17u);
  EXPECT_EQ(rect_fem.moving[2].x.size(), 2u);
  EXPECT_DOUBLE_EQ(rect_fem.location.x(), 0.0617576);
  EXPECT_DOUBLE_EQ(rect_fem.location.y(), 0.020984);
  EXPECT_DOUBLE_EQ(rect_fem.location.z(), 0.0014);
}

/// The atlas table bundled beside the model was extracted with another XML reader
/// (Python's xml.etree, see specimens/gait2392-right/PROVENANCE.md): every origin and
/// insertion read from the .osim must agree with it.
void expectAtlasMatchesTable(const std::string& model_path, const std::string& table_path) {
  const AtlasTable from_model = readAtlas(model_path);
  const AtlasTable table = readAtlasCsv(table_path, LengthUnit::Metre);
  EXPECT_EQ(from_model.file_unit, LengthUnit::Metre);
  ASSERT_EQ(from_model.muscles.size(), table.muscles.size());
  for (std::size_t m = 0; m < table.muscles.size(); ++m) {
    const AtlasMuscle& a = from_model.muscles[m];
    const AtlasMuscle& b = table.muscles[m];
    ASSERT_EQ(a.name, b.name);
    for (const auto& [pa, pb] : {std::pair{a.points.front(), b.points.front()}, std::pair{a.points.back(), b.points.back()}}) {
      EXPECT_EQ(pa.role, pb.role) << a.name;
      EXPECT_EQ(pa.body, pb.body) << a.name << " " << pa.role;
      // The table rounds MultiplierFunction products to 6 significant digits.
      EXPECT_LT((pa.position - pb.position).norm(), 1e-3) << a.name << " " << pa.role;  // mm
    }
  }
}

TEST(OsimModel, AgreesWithTheTableExtractedByAnotherReader) {
  expectAtlasMatchesTable(kGait2392, std::string(OSTEOSCALE_SPECIMENS) + "/gait2392-right/muscle_attachments.csv");
  // subject01 is the scaled model: its moving points are MultiplierFunctions of splines.
  expectAtlasMatchesTable(kSubject01,
                          std::string(OSTEOSCALE_SPECIMENS) + "/gait2392-subject01/muscle_attachments_subject01.csv");
  const OsimModel subject = readOsimModel(kSubject01);
  EXPECT_EQ(subject.markers.size(), 39u);
  EXPECT_NE(muscleOf(subject, "vas_lat_r").points.back().moving[0].multiplier, 1.0);
}

TEST(OsimModel, AnOsimAtlasIsInMetres) {
  EXPECT_THROW_WITH(readAtlas(kGait2392, LengthUnit::Millimetre), ParseError, "OpenSim models are in metres");
  const AtlasTable atlas = readAtlas(kGait2392, LengthUnit::Metre);
  const AtlasMuscle& glut = atlas.muscles.front();
  EXPECT_NEAR(glut.points.front().position.x(), -40.8, 1e-9);  // -0.0408 m
  EXPECT_EQ(atlas.via_points, 6u);
  EXPECT_EQ(glut.extra_values.at(0), "PathPoint PathPoint");
}

// --- functions ---------------------------------------------------------------------

TEST(OsimFunction, SimmSplineReproducesCubicsAndExtrapolatesAlongTheEndSlope) {
  // Forsythe-Malcolm-Moler end conditions make the spline exact for a cubic.
  const auto cubic = [](double q) { return 0.3 - 1.2 * q + 0.7 * q * q + 0.25 * q * q * q; };
  OsimFunction f{"SimmSpline", {-2.0, -1.3, -0.2, 0.5, 1.1, 2.4}, {}, 1.0};
  for (double q : f.x) f.y.push_back(cubic(q));
  for (double q = -2.0; q <= 2.4; q += 0.01) EXPECT_NEAR(f(q), cubic(q), 1e-12) << q;
  const double slope = -1.2 + 1.4 * 2.4 + 0.75 * 2.4 * 2.4;
  EXPECT_NEAR(f(3.0), cubic(2.4) + 0.6 * slope, 1e-11);
  f.multiplier = 2.5;
  EXPECT_NEAR(f(0.1), 2.5 * cubic(0.1), 1e-12);
  // Three knots: the interpolant through them.
  const OsimFunction three{"SimmSpline", {0.0, 1.0, 3.0}, {1.0, 2.0, -1.0}, 1.0};
  for (std::size_t k = 0; k < 3; ++k) EXPECT_NEAR(three(three.x[k]), three.y[k], 1e-15);
}

TEST(OsimFunction, NaturalSplineHasStraightEndsAndOtherTypesAreExact) {
  OsimFunction natural{"NaturalCubicSpline", {0.0, 0.5, 1.5, 2.0, 3.5}, {1.0, -1.0, 0.5, 2.0, 0.0}, 1.0};
  for (std::size_t k = 0; k < natural.x.size(); ++k) EXPECT_NEAR(natural(natural.x[k]), natural.y[k], 1e-14);
  // Zero second derivative at the ends: the second difference vanishes as h^3.
  const double h = 1e-4;
  EXPECT_NEAR((natural(h * 2) - 2 * natural(h) + natural(0.0)) / (h * h), 0.0, 1e-2);
  EXPECT_NEAR((natural(3.5) - 2 * natural(3.5 - h) + natural(3.5 - 2 * h)) / (h * h), 0.0, 1e-2);
  const OsimFunction line{"NaturalCubicSpline", {0.0, 1.0, 2.0, 4.0}, {1.0, 3.0, 5.0, 9.0}, 1.0};
  EXPECT_NEAR(line(3.3), 7.6, 1e-13);
  EXPECT_NEAR(line(5.0), 11.0, 1e-13);  // extrapolated along the end slope
  const OsimFunction linear{"PiecewiseLinearFunction", {0.0, 1.0, 3.0}, {0.0, 2.0, 1.0}, 1.0};
  EXPECT_DOUBLE_EQ(linear(2.0), 1.5);
  EXPECT_DOUBLE_EQ(linear(-1.0), -2.0);
  EXPECT_DOUBLE_EQ((OsimFunction{"Constant", {}, {0.25}, 1.0})(7.0), 0.25);
  EXPECT_DOUBLE_EQ((OsimFunction{"LinearFunction", {}, {2.0, -1.0}, 1.0})(3.0), 5.0);
}

// --- the scaled model ---------------------------------------------------------------

/// Walks two element trees side by side: the same elements, attributes and text, except
/// that numeric text may differ by @p tolerance (absolute, as read).
void expectSameTree(const pugi::xml_node& a, const pugi::xml_node& b, double tolerance, const std::string& path) {
  ASSERT_EQ(std::string(a.name()), std::string(b.name())) << path;
  ASSERT_EQ(a.type(), b.type()) << path;
  std::vector<std::pair<std::string, std::string>> attributes_a, attributes_b;
  for (const auto& attribute : a.attributes()) attributes_a.emplace_back(attribute.name(), attribute.value());
  for (const auto& attribute : b.attributes()) attributes_b.emplace_back(attribute.name(), attribute.value());
  EXPECT_EQ(attributes_a, attributes_b) << path;
  if (a.type() == pugi::node_pcdata) {
    std::istringstream sa(a.value()), sb(b.value());
    std::string ta, tb;
    while (true) {
      const bool more_a = static_cast<bool>(sa >> ta), more_b = static_cast<bool>(sb >> tb);
      ASSERT_EQ(more_a, more_b) << path;
      if (!more_a) break;
      char* end_a = nullptr;
      char* end_b = nullptr;
      const double va = std::strtod(ta.c_str(), &end_a), vb = std::strtod(tb.c_str(), &end_b);
      if (*end_a == '\0' && *end_b == '\0' && end_a != ta.c_str()) {
        EXPECT_NEAR(va, vb, tolerance) << path;
      } else {
        EXPECT_EQ(ta, tb) << path;
      }
    }
    return;
  }
  pugi::xml_node ca = a.first_child(), cb = b.first_child();
  for (; ca && cb; ca = ca.next_sibling(), cb = cb.next_sibling()) {
    expectSameTree(ca, cb, tolerance, path + "/" + ca.name() + "[" + ca.attribute("name").value() + "]");
  }
  EXPECT_EQ(static_cast<bool>(ca), static_cast<bool>(cb)) << path << ": a different number of children";
}

pugi::xml_document parsed(const std::string& text) {
  pugi::xml_document document;
  EXPECT_TRUE(document.load_string(text.c_str(), pugi::parse_full | pugi::parse_ws_pcdata));
  return document;
}

TEST(ScaledModel, AnIdentityFitGivesEveryLocationBackInAnIdenticalTree) {
  const OsimModel& model = gait2392();
  std::map<std::string, BoneMapping> bones;
  for (const OsimBody& body : model.bodies) {
    if (body.name != "ground") bones[body.name] = mappingOf(SimilarityTransform{});
  }
  const ScaledModel scaled = scaleModel(model, bones);
  const pugi::xml_document input = parsed(readFile(kGait2392)), output = parsed(scaled.text);
  expectSameTree(input.document_element(), output.document_element(), 1e-12, "");
  EXPECT_TRUE(scaled.mechanics.warnings.empty());
}

TEST(ScaledModel, ASimilarityFitIsTheScaleToolWithItsScaleOnThatBody) {
  // Issue 31, item 1: the body's frame on the subject is the atlas frame carried by the
  // fit, so every location on it becomes s x, wherever the subject lies in the scanner.
  const OsimModel& model = gait2392();
  std::mt19937_64 rng(3);
  SimilarityTransform fit;
  fit.scale = 0.93;
  fit.rotation = testing::randomRotation(rng);
  fit.translation = Eigen::Vector3d(400.0, -120.0, 935.0);
  const ScaledModel scaled = scaleModel(model, {{"tibia_r", mappingOf(fit)}});
  ASSERT_EQ(scaled.frames.size(), 1u);
  EXPECT_LT((scaled.frames[0].origin - fit.translation).norm(), 1e-12);
  EXPECT_LT((scaled.frames[0].axes - fit.rotation).norm(), 1e-12);
  ModelScalingOptions scale_tool;
  scale_tool.bodies["tibia_r"] = BodyScaling::factors(Eigen::Vector3d::Constant(0.93));
  EXPECT_EQ(scaled.text, scaleModelMechanics(model, scale_tool).text);
  const OsimModel back = parseOsimModel(scaled.text, "back");
  std::size_t on_tibia = 0;
  for (std::size_t m = 0; m < model.muscles.size(); ++m) {
    for (std::size_t p = 0; p < model.muscles[m].points.size(); ++p) {
      const OsimPathPoint& in = model.muscles[m].points[p];
      const OsimPathPoint& out = back.muscles[m].points[p];
      if (in.body != "tibia_r") {
        EXPECT_EQ(out.location, in.location) << model.muscles[m].name;  // bit for bit
        continue;
      }
      EXPECT_LT((out.location - 0.93 * in.location).norm(), 1e-9) << model.muscles[m].name;
      ++on_tibia;
    }
  }
  EXPECT_GT(on_tibia, 30u);
  // The muscles that cross the tibia are rescaled; the others keep their parameters.
  const auto muscle = [&](const std::string& name) {
    for (const MuscleScaling& m : scaled.mechanics.muscles) {
      if (m.muscle == name) return m;
    }
    return MuscleScaling{};
  };
  EXPECT_TRUE(muscle("tib_ant_r").scaled);
  EXPECT_LT(*muscle("tib_ant_r").optimal_fiber_length_after, *muscle("tib_ant_r").optimal_fiber_length_before);
  EXPECT_FALSE(muscle("glut_med1_r").scaled);
}

TEST(ScaledModel, AMirrorWritesTheCounterpartBodyScaledBySAndSaysSo) {
  const OsimModel& model = gait2392();
  std::mt19937_64 rng(5);
  SimilarityTransform mirror;
  mirror.scale = 1.1;
  mirror.rotation = testing::randomRotation(rng) * reflectionMatrix(MirrorPlane::Z);
  mirror.translation = Eigen::Vector3d(-30.0, 800.0, 12.0);
  const BoneMapping mapping = mappingOf(mirror);
  const ScaledModel scaled = scaleModel(model, {{"tibia_r", mapping}});
  ASSERT_EQ(scaled.frames.size(), 1u);
  const SubjectBodyFrame& frame = scaled.frames[0];
  EXPECT_EQ(frame.body, "tibia_l");
  EXPECT_NEAR(frame.axes.determinant(), 1.0, 1e-12);  // a proper rotation: OpenSim's frames are right-handed
  // A right-tibia point x mapped onto the subject lies, in tibia_l's frame, at s M x.
  const Eigen::Vector3d x(12.0, -200.0, 25.0);
  const Eigen::Vector3d expected = 1.1 * Eigen::Vector3d(x.x(), x.y(), -x.z());
  EXPECT_LT((frame.toBody(mapping.apply(x)) - expected).norm(), 1e-9);
  ASSERT_FALSE(scaled.notes.empty());
  EXPECT_NE(scaled.notes[0].find("written as 'tibia_l'"), std::string::npos) << scaled.notes[0];
  const OsimModel back = parseOsimModel(scaled.text, "back");
  EXPECT_EQ(muscleOf(back, "tib_ant_r").points.front().location, muscleOf(model, "tib_ant_r").points.front().location);
  EXPECT_LT((muscleOf(back, "tib_ant_l").points.front().location - 1.1 * muscleOf(model, "tib_ant_l").points.front().location)
                .norm(),
            1e-12);
  // Every marker on tibia_l goes with it, whatever its name; tibia_r's stay.
  for (std::size_t k = 0; k < model.markers.size(); ++k) {
    const double factor = model.markers[k].body == "tibia_l" ? 1.1 : 1.0;
    EXPECT_LT((back.markers[k].location - factor * model.markers[k].location).norm(), 1e-12) << model.markers[k].name;
  }
}

TEST(ScaledModel, AnAffineFitWritesItsStretchInTheBodysFrame) {
  const OsimModel& model = gait2392();
  std::mt19937_64 rng(7);
  const Eigen::Matrix3d rotation = testing::randomRotation(rng);
  Eigen::Matrix3d stretch;  // symmetric positive-definite
  stretch << 1.10, 0.03, -0.02, 0.03, 0.94, 0.05, -0.02, 0.05, 1.04;
  BoneMapping mapping = mappingOf(SimilarityTransform{});
  mapping.model.kind = ModelKind::Affine;
  mapping.model.affine.leftCols<3>() = rotation * stretch;
  mapping.model.affine.col(3) = Eigen::Vector3d(100.0, 200.0, 300.0);
  const ScaledModel scaled = scaleModel(model, {{"tibia_r", mapping}});
  const SubjectBodyFrame& frame = scaled.frames.at(0);
  EXPECT_LT((frame.axes - rotation).norm(), 1e-12);
  EXPECT_LT((frame.scaling.stretch - stretch).norm(), 1e-12);
  const OsimModel back = parseOsimModel(scaled.text, "back");
  const OsimPathPoint& in = muscleOf(model, "tib_ant_r").points.front();
  EXPECT_LT((muscleOf(back, "tib_ant_r").points.front().location - stretch * in.location).norm(), 1e-12);
  // Its mass follows its volume, det U.
  for (const BodyMassScaling& b : scaled.mechanics.bodies) {
    EXPECT_NEAR(b.mass_after / b.mass_before, b.body == "tibia_r" ? stretch.determinant() : 1.0, 1e-12) << b.body;
  }
  // On the femur, the knee's translation functions are carried through the map: at each
  // knot the tibia's origin lies at U p(q) in the femur's new frame (the offset is at 0).
  const ScaledModel femur = scaleModel(model, {{"femur_r", mapping}});
  const OsimModel femur_back = parseOsimModel(femur.text, "femur");
  const auto knee = [](const OsimModel& m) {
    for (const OsimJoint& j : readMechanics(m).joints) {
      if (j.name == "knee_r") return j;
    }
    return OsimJoint{};
  };
  const OsimJoint before = knee(model), after = knee(femur_back);
  ASSERT_EQ(after.spatial_transform.size(), 6u);
  for (double q : before.spatial_transform[3].function.x) {
    const std::map<std::string, double> at{{"knee_angle_r", q}};
    const Eigen::Vector3d expected = stretch * before.parentToChild(at).translation();
    EXPECT_LT((after.parentToChild(at).translation() - expected).norm(), 1e-12) << q;
  }
}

/// The fit that puts @p body where the model's default pose puts it in ground, then
/// carries ground by @p common (mm): what a subject scanned whole looks like.
BoneMapping poseFit(const std::string& body, const SimilarityTransform& common) {
  const OsimModel& model = gait2392();
  const Eigen::Isometry3d pose = bodyPoses(model, readMechanics(model), model.coordinate_defaults).at(body);
  SimilarityTransform fit;
  fit.scale = common.scale;
  fit.rotation = common.rotation * pose.linear();
  fit.translation = common.apply(Eigen::Vector3d(1000.0 * pose.translation()));
  return mappingOf(fit);
}

TEST(ScaledModel, TheKneeCentreByTheFemursFitAndByTheTibiasAgreeWhenTheFitsDo) {
  const OsimModel& model = gait2392();
  std::mt19937_64 rng(11);
  SimilarityTransform scanner;
  scanner.scale = 1.05;
  scanner.rotation = testing::randomRotation(rng);
  scanner.translation = Eigen::Vector3d(10.0, 20.0, 900.0);
  const ScaledModel agreeing =
      scaleModel(model, {{"femur_r", poseFit("femur_r", scanner)}, {"tibia_r", poseFit("tibia_r", scanner)}});
  ASSERT_EQ(agreeing.joints.size(), 1u);
  EXPECT_EQ(agreeing.joints[0].joint, "knee_r");
  // Both bones of one scan, each fitted exactly: the two halves of the knee meet.
  EXPECT_LT(agreeing.joints[0].distance, 1e-9);
  EXPECT_TRUE(agreeing.warnings.empty());
  SimilarityTransform shifted = scanner;
  shifted.translation.y() += 40.0;  // the tibia's fit 40 mm off the femur's
  const ScaledModel disagreeing =
      scaleModel(model, {{"femur_r", poseFit("femur_r", scanner)}, {"tibia_r", poseFit("tibia_r", shifted)}});
  EXPECT_NEAR(disagreeing.joints[0].distance, 40.0, 1e-9);
  ASSERT_EQ(disagreeing.warnings.size(), 1u);
  EXPECT_NE(disagreeing.warnings[0].message.find("joint 'knee_r': the fits of 'femur_r' and 'tibia_r' put its centre 40.0 mm "
                                         "apart"),
            std::string::npos)
      << disagreeing.warnings[0].message;
  EXPECT_EQ(disagreeing.warnings[0].code, "osim.joint_centres_apart");
}

TEST(ScaledModel, TheSubjectsBoneIsTheBodysFirstGeometry) {
  const OsimModel& model = gait2392();
  ScaledModelOptions options;
  options.subject_geometry["tibia_r"] = "tibia_r_subject.vtp";
  options.specimen_geometry["tibia_r"] = {"tibia_r_mapped.vtp", "fibula_mapped.vtp"};
  SimilarityTransform fit;
  fit.scale = 1.2;
  const OsimModel back = parseOsimModel(scaleModel(model, {{"tibia_r", mappingOf(fit)}}, options).text, "back");
  const OsimBody* tibia = back.body("tibia_r");
  ASSERT_EQ(tibia->geometry.size(), 3u);
  EXPECT_EQ(tibia->geometry[0].file, "tibia_r_subject.vtp");
  EXPECT_EQ(tibia->geometry[1].file, "tibia_r_mapped.vtp");
  EXPECT_EQ(tibia->geometry[2].file, "fibula_mapped.vtp");
  for (const OsimGeometry& g : tibia->geometry) EXPECT_EQ(g.scale_factors, Eigen::Vector3d::Ones()) << g.file;
  EXPECT_EQ(back.body("femur_r")->geometry[0].file, "femur_r.vtp");
  options.specimen_geometry["tibia_r"].pop_back();
  EXPECT_THROW(scaleModel(model, {{"tibia_r", mappingOf(fit)}}, options), InvalidArgumentError);
}

const char* kMarkerModel = R"(<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="30000">
  <Model name="markers">
    <BodySet><objects><Body name="ground"/><Body name="tibia_r"/><Body name="tibia_l"/></objects></BodySet>
    <MarkerSet><objects>
      <Marker name="R.Knee"><body>tibia_r</body><location>0.01 -0.1 0.02</location></Marker>
      <Marker name="L.Knee"><body>tibia_l</body><location>0.01 -0.1 -0.02</location></Marker>
      <Marker name="RKJC"><body>tibia_r</body><location>0 0 0</location></Marker>
      <Marker name="LKJC"><body>tibia_l</body><location>0 0 0</location></Marker>
      <Marker name="MedMal"><body>tibia_r</body><location>0.005 -0.4 -0.03</location></Marker>
      <Marker name="Malleolus_med"><body>tibia_l</body><location>0.004 -0.401 0.031</location></Marker>
      <Marker name="Lonely"><body>tibia_r</body><location>0.1 0.2 0.3</location></Marker>
    </objects></MarkerSet>
  </Model>
</OpenSimDocument>
)";

TEST(ScaledModel, OnAMirrorEveryMarkerGoesWithItsBodyWhateverItsName) {
  // Issue 35, item 3: the counterpart body's markers (LKJC, or no side token at all) are
  // scaled with it; a marker the counterpart lacks goes onto it, with a note.
  const OsimModel model = parseOsimModel(kMarkerModel, "markers.osim");
  SimilarityTransform mirror;
  mirror.scale = 2.0;
  mirror.rotation = reflectionMatrix(MirrorPlane::Z);
  const ScaledModel scaled = scaleModel(model, {{"tibia_r", mappingOf(mirror)}});
  const OsimModel back = parseOsimModel(scaled.text, "back");
  const auto marker = [&](const OsimModel& m, const std::string& name) {
    for (const OsimMarker& k : m.markers) {
      if (k.name == name) return k;
    }
    ADD_FAILURE() << name;
    return OsimMarker{};
  };
  for (const char* left : {"L.Knee", "LKJC", "Malleolus_med"}) {
    EXPECT_LT((marker(back, left).location - 2.0 * marker(model, left).location).norm(), 1e-15) << left;
    EXPECT_EQ(marker(back, left).body, "tibia_l");
  }
  for (const char* right : {"R.Knee", "RKJC", "MedMal"}) {
    EXPECT_EQ(marker(back, right).location, marker(model, right).location) << right;  // the atlas side as it was
    EXPECT_EQ(marker(back, right).body, "tibia_r");
  }
  EXPECT_EQ(marker(back, "Lonely").body, "tibia_l");
  EXPECT_LT((marker(back, "Lonely").location - Eigen::Vector3d(0.2, 0.4, -0.6)).norm(), 1e-15);
  EXPECT_NE(std::find_if(scaled.notes.begin(), scaled.notes.end(),
                         [](const std::string& n) { return n.find("marker 'Lonely' has no counterpart on 'tibia_l'") == 0; }),
            scaled.notes.end());
}

// --- OpenSim 3.x and malformed models ------------------------------------------------

const char* kOpenSim3 = R"(<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="30000">
  <Model name="three">
    <BodySet><objects>
      <Body name="ground"/>
      <Body name="tibia_r">
        <VisibleObject><geometry_files> tibia_r.vtp fibula.vtp</geometry_files></VisibleObject>
      </Body>
    </objects></BodySet>
    <ForceSet><objects>
      <Thelen2003Muscle name="soleus_r">
        <GeometryPath><PathPointSet><objects>
          <PathPoint name="soleus_r-P1"><location> -0.0024 -0.1533 0.0071</location><body>tibia_r</body></PathPoint>
          <PathPoint name="soleus_r-P2"><location>0 0.031 -0.0053</location><body>ground</body></PathPoint>
        </objects></PathPointSet></GeometryPath>
      </Thelen2003Muscle>
    </objects></ForceSet>
    <MarkerSet><objects>
      <Marker name="R.Ankle.Med"><body>tibia_r</body><location>0.006 -0.3888 -0.038</location></Marker>
    </objects></MarkerSet>
  </Model>
</OpenSimDocument>
)";

TEST(OsimModel, ReadsOpenSim3) {
  const OsimModel model = parseOsimModel(kOpenSim3, "three.osim");
  EXPECT_EQ(model.version, 30000);
  ASSERT_EQ(model.muscles.size(), 1u);
  EXPECT_EQ(model.muscles[0].points[0].body, "tibia_r");
  EXPECT_EQ(model.muscles[0].points[0].location, Eigen::Vector3d(-0.0024, -0.1533, 0.0071));
  ASSERT_EQ(model.body("tibia_r")->geometry.size(), 2u);
  EXPECT_EQ(model.body("tibia_r")->geometry[1].file, "fibula.vtp");
  ASSERT_EQ(model.markers.size(), 1u);
  EXPECT_EQ(model.markers[0].body, "tibia_r");
  SimilarityTransform scale;
  scale.scale = 2.0;
  const OsimModel back = parseOsimModel(scaleModel(model, {{"tibia_r", mappingOf(scale)}}).text, "back");
  EXPECT_LT((back.markers[0].location - Eigen::Vector3d(0.012, -0.7776, -0.076)).norm(), 1e-15);
  EXPECT_EQ(back.muscles[0].points[1].location, Eigen::Vector3d(0, 0.031, -0.0053));
}

TEST(OsimModel, MalformedModelsNameFileLineAndElement) {
  const std::string good = kOpenSim3;
  const auto replaced = [&](const std::string& from, const std::string& to) {
    std::string text = good;
    text.replace(text.find(from), from.size(), to);
    return text;
  };
  EXPECT_THROW_WITH(parseOsimModel(good.substr(0, good.size() / 2), "t.osim"), ParseError, "not a well-formed");
  EXPECT_THROW_WITH(parseOsimModel(replaced("<body>tibia_r</body></PathPoint>", "</PathPoint>"), "t.osim"),
                    ParseError, "t.osim:13: muscle 'soleus_r', PathPoint 'soleus_r-P1': no frame");
  EXPECT_THROW_WITH(parseOsimModel(replaced("<body>tibia_r</body></PathPoint>", "<body>tibia_x</body></PathPoint>"),
                                   "t.osim"),
                    ParseError, "frame 'tibia_x' names no body");
  EXPECT_THROW_WITH(parseOsimModel(replaced("0 0.031 -0.0053", "0 0.031"), "t.osim"), ParseError,
                    "t.osim:14: muscle 'soleus_r', PathPoint 'soleus_r-P2': <location> holds 2 number(s), expected 3");
  EXPECT_THROW_WITH(parseOsimModel(replaced("0 0.031 -0.0053", "0 nan 1"), "t.osim"), ParseError, "not finite");
  const std::string moving = replaced(
      "<PathPoint name=\"soleus_r-P2\"><location>0 0.031 -0.0053</location><body>ground</body></PathPoint>",
      "<MovingPathPoint name=\"m\"><body>tibia_r</body>"
      "<x_location><SimmSpline><x>0 1 2</x><y>0 1</y></SimmSpline></x_location>"
      "<y_location><Constant><value>0</value></Constant></y_location>"
      "<z_location><Constant><value>0</value></Constant></z_location></MovingPathPoint>");
  EXPECT_THROW_WITH(parseOsimModel(moving, "t.osim"), ParseError, "SimmSpline has 3 knot(s) in <x> but 2 value(s)");
  EXPECT_THROW_WITH(parseOsimModel("<OpenSimDocument/>", "t.osim"), ParseError, "no <OpenSimDocument> with a <Model>");
}

}  // namespace
}  // namespace osteoscale
