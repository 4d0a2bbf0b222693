#include "osteoscale/core/atomic_file.h"
#include "osteoscale/opensim/opensim.h"
#include "test_support.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <pugixml.hpp>

#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <sstream>

namespace osteoscale {
namespace {

const std::string kGait2392 = std::string(OSTEOSCALE_SPECIMENS) + "/gait2392-right/gait2392_millard2012muscle.osim";
const std::string kSubject01 = std::string(OSTEOSCALE_SPECIMENS) + "/gait2392-subject01/subject01.osim";

const OsimModel& gait2392() {
  static const OsimModel model = readOsimModel(kGait2392);
  return model;
}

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

std::map<std::string, BoneMapping> everyBody(const OsimModel& model, const SimilarityTransform& transform) {
  std::map<std::string, BoneMapping> bones;
  for (const OsimBody& body : model.bodies) bones[body.name] = mappingOf(transform);
  return bones;
}

TEST(ScaledModel, AnIdentityFitGivesEveryLocationBackInAnIdenticalTree) {
  const OsimModel& model = gait2392();
  const ScaledModel scaled = scaleModel(model, everyBody(model, SimilarityTransform{}));
  EXPECT_EQ(scaled.moving_points, 8u);  // the quadriceps of both legs
  const pugi::xml_document input = parsed(readFile(kGait2392)), output = parsed(scaled.text);
  expectSameTree(input.document_element(), output.document_element(), 1e-12, "");
  // Moving points: on the union of their knots now, and equal where they were defined.
  const OsimModel back = parseOsimModel(scaled.text, "back");
  const OsimPathPoint& before = muscleOf(model, "vas_lat_r").points.back();
  const OsimPathPoint& after = muscleOf(back, "vas_lat_r").points.back();
  for (int k = 0; k < 3; ++k) {
    for (double q : before.moving[k].x) EXPECT_NEAR(after.moving[k](q), before.moving[k](q), 1e-12) << k << " " << q;
  }
}

TEST(ScaledModel, AnIsotropicScaleMovesEachLocationToSTimesItAsTheScaleToolDoes) {
  const OsimModel& model = gait2392();
  SimilarityTransform scale;
  scale.scale = 1.17;
  const ScaledModel scaled = scaleModel(model, {{"tibia_r", mappingOf(scale)}, {"femur_r", mappingOf(scale)}});
  const OsimModel back = parseOsimModel(scaled.text, "back");
  ASSERT_EQ(back.muscles.size(), model.muscles.size());
  std::size_t checked = 0;
  for (std::size_t m = 0; m < model.muscles.size(); ++m) {
    for (std::size_t p = 0; p < model.muscles[m].points.size(); ++p) {
      const OsimPathPoint& in = model.muscles[m].points[p];
      const OsimPathPoint& out = back.muscles[m].points[p];
      const bool fitted = in.body == "tibia_r" || in.body == "femur_r";
      EXPECT_LT((out.location - (fitted ? 1.17 : 1.0) * in.location).norm(), 1e-15) << model.muscles[m].name << p;
      if (fitted && in.type == "MovingPathPoint") {
        for (int k = 0; k < 3; ++k) {
          for (double q : in.moving[k].x) EXPECT_NEAR(out.moving[k](q), 1.17 * in.moving[k](q), 1e-15);
        }
      }
      checked += fitted;
    }
  }
  EXPECT_EQ(checked, scaled.mapped_points);
  EXPECT_GT(checked, 60u);
}

TEST(ScaledModel, BodiesWithoutAFitAreUntouchedAndTheOutputRoundTrips) {
  const OsimModel& model = gait2392();
  std::mt19937_64 rng(3);
  SimilarityTransform fit;
  fit.scale = 0.93;
  fit.rotation = testing::randomRotation(rng);
  fit.translation = Eigen::Vector3d(400.0, -120.0, 35.0);
  const std::map<std::string, BoneMapping> bones{{"tibia_r", mappingOf(fit)}};
  const ScaledModel scaled = scaleModel(model, bones);
  const OsimModel back = parseOsimModel(scaled.text, "back");
  for (std::size_t m = 0; m < model.muscles.size(); ++m) {
    for (std::size_t p = 0; p < model.muscles[m].points.size(); ++p) {
      const OsimPathPoint& in = model.muscles[m].points[p];
      const OsimPathPoint& out = back.muscles[m].points[p];
      EXPECT_EQ(out.body, in.body);
      if (in.body != "tibia_r") {
        EXPECT_EQ(out.location, in.location) << model.muscles[m].name;  // bit for bit
        continue;
      }
      const Eigen::Vector3d expected = fit.apply(Eigen::Vector3d(1000.0 * in.location)) / 1000.0;
      EXPECT_LT((out.location - expected).norm(), 1e-15) << model.muscles[m].name;
    }
  }
  // What the table says and what the model says agree.
  ScalingOptions options;
  options.keep_unmapped = true;
  const ScaledAtlas table = scaleAtlas(atlasFromModel(model), bones, options);
  const AtlasTable from_back = atlasFromModel(back);
  for (std::size_t m = 0; m < table.muscles.size(); ++m) {
    for (std::size_t p = 0; p < table.muscles[m].points.size(); ++p) {
      EXPECT_LT((from_back.muscles[m].points[p].position - table.muscles[m].points[p].subject).norm(), 1e-9);
    }
  }
  // A moving point under a rotation: sampled on the union of its knots, and mapped there.
  const OsimPathPoint& moving_in = muscleOf(model, "rect_fem_r").points.back();
  const OsimPathPoint& moving_out = muscleOf(back, "rect_fem_r").points.back();
  EXPECT_EQ(moving_out.moving[2].x.size(), 18u);  // 17 knots of x and y, and z's 0.1745
  for (double q : moving_out.moving[0].x) {
    const Eigen::Vector3d in(moving_in.moving[0](q), moving_in.moving[1](q), moving_in.moving[2](q));
    const Eigen::Vector3d out(moving_out.moving[0](q), moving_out.moving[1](q), moving_out.moving[2](q));
    EXPECT_LT((out - fit.apply(Eigen::Vector3d(1000.0 * in)) / 1000.0).norm(), 1e-15) << q;
  }
  // Written again, it is the same text.
  EXPECT_EQ(scaleModel(back, {}).text, scaled.text);
}

TEST(ScaledModel, AMirrorWritesOntoTheOtherSidesMusclesAndSaysSo) {
  const OsimModel& model = gait2392();
  SimilarityTransform mirror;
  mirror.rotation = reflectionMatrix(MirrorPlane::Z);
  const ScaledModel scaled = scaleModel(model, {{"tibia_r", mappingOf(mirror)}});
  ASSERT_EQ(scaled.notes.size(), 1u);
  EXPECT_NE(scaled.notes[0].find("onto the counterpart muscles' points on 'tibia_l'"), std::string::npos) << scaled.notes[0];
  const OsimModel back = parseOsimModel(scaled.text, "back");
  const OsimPathPoint& right = muscleOf(model, "tib_ant_r").points.front();
  EXPECT_EQ(muscleOf(back, "tib_ant_r").points.front().location, right.location);  // the right side as it was
  const OsimPathPoint& left = muscleOf(back, "tib_ant_l").points.front();
  EXPECT_EQ(left.body, "tibia_l");
  EXPECT_LT((left.location - Eigen::Vector3d(right.location.x(), right.location.y(), -right.location.z())).norm(),
            1e-15);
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
  // Markers whose names carry no side token (LKJC, or none at all) used to keep their
  // generic place on a mirror, beside one that moved.
  const OsimModel model = parseOsimModel(kMarkerModel, "markers.osim");
  SimilarityTransform mirror;
  mirror.scale = 2.0;
  mirror.rotation = reflectionMatrix(MirrorPlane::Z);
  const ScaledModel scaled = scaleModel(model, {{"tibia_r", mappingOf(mirror)}});
  const OsimModel back = parseOsimModel(scaled.text, "back");
  const auto marker = [&](const std::string& name) {
    for (const OsimMarker& m : back.markers) {
      if (m.name == name) return m;
    }
    ADD_FAILURE() << name;
    return OsimMarker{};
  };
  const auto mapped = [&](const std::string& name) {
    for (const OsimMarker& m : model.markers) {
      if (m.name == name) return Eigen::Vector3d(2.0 * m.location.x(), 2.0 * m.location.y(), -2.0 * m.location.z());
    }
    return Eigen::Vector3d(Eigen::Vector3d::Constant(NAN));
  };
  // By side token, by L/R prefix, and by the mirrored place within 10 mm: each right
  // marker's mapped place is written onto its left counterpart; the right one stays.
  for (const auto& [right, left] : {std::pair{"R.Knee", "L.Knee"}, std::pair{"RKJC", "LKJC"},
                                    std::pair{"MedMal", "Malleolus_med"}}) {
    EXPECT_LT((marker(left).location - mapped(right)).norm(), 1e-15) << left;
    EXPECT_EQ(marker(left).body, "tibia_l");
  }
  EXPECT_EQ(marker("R.Knee").location, Eigen::Vector3d(0.01, -0.1, 0.02));
  EXPECT_EQ(marker("MedMal").location, Eigen::Vector3d(0.005, -0.4, -0.03));
  // Without a counterpart: moved onto the other side's body, and said so.
  EXPECT_EQ(marker("Lonely").body, "tibia_l");
  EXPECT_LT((marker("Lonely").location - mapped("Lonely")).norm(), 1e-15);
  ASSERT_FALSE(scaled.notes.empty());
  EXPECT_NE(scaled.notes.front().find("marker 'Lonely' has no counterpart on 'tibia_l'"), std::string::npos)
      << scaled.notes.front();
  EXPECT_EQ(scaled.mapped_points, 4u);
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
