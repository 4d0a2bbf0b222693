// OpenSim's Scale Tool reproduced: the bundled subject01.osim is gait2392 as the Scale
// Tool scaled it (specimens/gait2392-subject01/PROVENANCE.md), with the factors and
// subject mass recorded in docs/opensim.md. Forward kinematics and lengths are checked
// against hand-computed truth on small models.

#include "osteoscale/core/error.h"
#include "osteoscale/opensim/kinematics.h"
#include "osteoscale/opensim/scale_tool.h"
#include "osteoscale/opensim/wrapping.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "osim_support.h"
#include <pugixml.hpp>

#include <cmath>
#include <map>
#include <sstream>

namespace osteoscale {
namespace {

using testing::gait2392;
using testing::kGait2392;
using testing::kSubject01;
using testing::subject01;

/// subject01's factors in full precision: the multipliers on its moving points and knee
/// translations (docs/opensim.md, "Reproducing the Scale Tool").
std::map<std::string, double> subject01Factors() {
  std::map<std::string, double> f{{"pelvis", 1.02457703783319}, {"torso", 1.07971989182957}};
  for (const char* side : {"_r", "_l"}) {
    const std::string s(side);
    f["femur" + s] = 1.14724;
    f["tibia" + s] = 0.988523;
    f["talus" + s] = 1.11397807405311;
    f["calcn" + s] = 1.02708476828216;
    f["toes" + s] = 1.02708476828216;
  }
  return f;
}

ModelScalingOptions subject01Options() {
  ModelScalingOptions options;
  for (const auto& [body, s] : subject01Factors()) options.bodies[body] = BodyScaling::factors(Eigen::Vector3d::Constant(s));
  options.subject_mass = 72.6;
  return options;
}

const ScaledMechanics& reproduced() {
  static const ScaledMechanics scaled = scaleModelMechanics(gait2392(), subject01Options());
  return scaled;
}

/// The tolerance of a number written with 6 significant digits: half a unit of its 6th digit.
double sixDigits(double value) {
  if (value == 0.0) return 1e-15;
  return 0.5 * std::pow(10.0, std::floor(std::log10(std::abs(value))) - 5.0) * 1.000001;
}

TEST(ScaleTool, ReproducesSubject01sFibreAndTendonSlackLengths) {
  const OsimModel scaled = parseOsimModel(reproduced().text, "reproduced");
  const OsimMechanics ours = readMechanics(scaled);
  const OsimMechanics theirs = readMechanics(subject01());
  ASSERT_EQ(ours.muscles.size(), 92u);
  const OsimMechanics generic_mechanics = readMechanics(gait2392());
  int compared = 0;
  double largest_change = 0.0;
  for (const auto& [name, parameters] : theirs.muscles) {
    const OsimMuscleParameters& mine = ours.muscles.at(name);
    const OsimMuscleParameters& generic = generic_mechanics.muscles.at(name);
    EXPECT_NEAR(*mine.optimal_fiber_length / *parameters.optimal_fiber_length, 1.0, 1e-9) << name;
    EXPECT_NEAR(*mine.tendon_slack_length / *parameters.tendon_slack_length, 1.0, 1e-9) << name;
    largest_change = std::max(largest_change, std::abs(*mine.optimal_fiber_length / *generic.optimal_fiber_length - 1.0));
    compared += 2;
  }
  EXPECT_EQ(compared, 184);
  EXPECT_GT(largest_change, 0.05);  // the check has teeth: the Scale Tool changed them by more than 5 %
  EXPECT_TRUE(reproduced().warnings.empty());
}

TEST(ScaleTool, ReproducesSubject01sMassesAndInertias) {
  const OsimMechanics ours = readMechanics(parseOsimModel(reproduced().text, "reproduced"));
  const OsimMechanics theirs = readMechanics(subject01());
  EXPECT_NEAR(reproduced().model_mass_after, 72.6, 1e-12);
  for (const auto& [body, inertial] : theirs.inertial) {
    EXPECT_NEAR(ours.inertial.at(body).mass / inertial.mass, 1.0, 1e-12) << body;
    for (int k = 0; k < 6; ++k) {
      EXPECT_NEAR(ours.inertial.at(body).inertia[k], inertial.inertia[k], sixDigits(inertial.inertia[k]))
          << body << " inertia " << k;
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(ours.inertial.at(body).mass_center[k], inertial.mass_center[k], sixDigits(inertial.mass_center[k]))
          << body;
    }
  }
}

TEST(ScaleTool, ReproducesSubject01sJointFramesAndPathPoints) {
  const OsimModel scaled = parseOsimModel(reproduced().text, "reproduced");
  const OsimMechanics ours = readMechanics(scaled);
  const OsimMechanics theirs = readMechanics(subject01());
  ASSERT_EQ(ours.joints.size(), theirs.joints.size());
  for (std::size_t j = 0; j < ours.joints.size(); ++j) {
    const OsimJoint& a = ours.joints[j];
    const OsimJoint& b = theirs.joints[j];
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(a.parent.translation[k], b.parent.translation[k], sixDigits(b.parent.translation[k])) << a.name;
      EXPECT_NEAR(a.child.translation[k], b.child.translation[k], sixDigits(b.child.translation[k])) << a.name;
    }
    // The joint's motion over its coordinate's whole range: the knee's translations are
    // scaled by the femur's factor, whose multiplier subject01 holds in full precision.
    for (double q = -2.0; q <= 0.17; q += 0.01) {
      std::map<std::string, double> at;
      for (const std::string& c : a.coordinates) at[c] = q;
      EXPECT_LT((a.parentToChild(at).matrix() - b.parentToChild(at).matrix()).norm(), 1e-12) << a.name << " at " << q;
    }
  }
  // Every path point, in the default pose, and each moving point at its knots' range.
  ASSERT_EQ(scaled.muscles.size(), subject01().muscles.size());
  std::size_t points = 0;
  for (std::size_t m = 0; m < scaled.muscles.size(); ++m) {
    for (std::size_t i = 0; i < scaled.muscles[m].points.size(); ++i) {
      const OsimPathPoint& a = scaled.muscles[m].points[i];
      const OsimPathPoint& b = subject01().muscles[m].points[i];
      for (int k = 0; k < 3; ++k) {
        const double tolerance = a.type == "MovingPathPoint" ? 1e-12 : sixDigits(b.location[k]);
        EXPECT_NEAR(a.location[k], b.location[k], tolerance) << scaled.muscles[m].name << " point " << a.name;
      }
      ++points;
    }
  }
  EXPECT_GT(points, 250u);
}

TEST(ScaleTool, TheReproductionSeesAFactorOffByOnePartInAMillion) {
  // The 1e-9 tolerance has teeth: one femur factor off by 1e-6 moves fibre lengths by more.
  ModelScalingOptions options = subject01Options();
  options.bodies["femur_r"] = BodyScaling::factors(Eigen::Vector3d::Constant(1.14724 * (1 + 1e-6)));
  const ScaledMechanics off = scaleModelMechanics(gait2392(), options);
  const OsimMechanics ours = readMechanics(parseOsimModel(off.text, "off"));
  const OsimMechanics theirs = readMechanics(subject01());
  double worst = 0.0;
  for (const auto& [name, p] : theirs.muscles) {
    worst = std::max(worst, std::abs(*ours.muscles.at(name).optimal_fiber_length / *p.optimal_fiber_length - 1.0));
  }
  EXPECT_GT(worst, 1e-8);  // a factor off by 1e-6 is seen at the 1e-9 tolerance
}

TEST(ScaleTool, AUniformFactorScalesEveryLengthByIt) {
  ModelScalingOptions options;
  const double s = 1.0731;
  for (const OsimBody& body : gait2392().bodies) {
    if (body.name != "ground") options.bodies[body.name] = BodyScaling::factors(Eigen::Vector3d::Constant(s));
  }
  const ScaledMechanics scaled = scaleModelMechanics(gait2392(), options);
  ASSERT_EQ(scaled.muscles.size(), 92u);
  for (const MuscleScaling& m : scaled.muscles) {
    EXPECT_TRUE(m.scaled) << m.muscle;
    EXPECT_NEAR(m.length_after / m.length_before, s, 1e-12) << m.muscle;
    EXPECT_NEAR(*m.optimal_fiber_length_after / *m.optimal_fiber_length_before, s, 1e-12) << m.muscle;
  }
  // Without a subject mass, each mass follows its volume: s^3.
  for (const BodyMassScaling& b : scaled.bodies) EXPECT_NEAR(b.mass_after / b.mass_before, s * s * s, 1e-12) << b.body;
}

/// One body welded to ground, with the given mass and inertia (Ixx Iyy Izz Ixy Ixz Iyz).
std::string oneBodyModel(double mass, const std::array<double, 6>& i) {
  return fmt::format(R"(<OpenSimDocument Version="40000"><Model name="m"><Ground name="ground"/>
<BodySet><objects><Body name="pelvis"><mass>{}</mass><mass_center>0 0 0</mass_center>
<inertia>{} {} {} {} {} {}</inertia></Body></objects></BodySet>
<JointSet><objects><WeldJoint name="w"><socket_parent_frame>/ground</socket_parent_frame>
<socket_child_frame>/bodyset/pelvis</socket_child_frame></WeldJoint></objects></JointSet></Model></OpenSimDocument>)",
                     mass, i[0], i[1], i[2], i[3], i[4], i[5]);
}

TEST(ScaleTool, TheScaleToolsInertiaRuleReproducesRajagopalsNonUniformPelvis) {
  // OpenSim's Scale Tool output for Rajagopal 2015, subject 1 (opensim-models,
  // Pipelines/Rajagopal/outputReference/subject01_scaled.osim): the pelvis, 11.777 kg with
  // moments (0.1028, 0.0871, 0.0579) kg m^2, scaled by (0.988696729499681, 1.01946721299727,
  // 1.12645062541196) with the mass distribution kept (every mass x 0.9668555955241115),
  // became 11.3866583484875 kg with moments (0.118814541524064, 0.118814541524064,
  // 0.0564256459240921): Iyy rose 36 %, the cylinder the Scale Tool takes the body for.
  const std::string model = oneBodyModel(11.777, {0.1028, 0.0871, 0.0579, 0, 0, 0});
  ModelScalingOptions options;
  options.bodies["pelvis"] = BodyScaling::factors({0.988696729499681, 1.01946721299727, 1.12645062541196});
  options.subject_mass = 11.777 * 0.9668555955241115;
  options.inertia = InertiaRule::ScaleTool;
  const ScaledMechanics scaled = scaleModelMechanics(parseOsimModel(model, "m"), options);
  const OsimMechanics read = readMechanics(parseOsimModel(scaled.text, "scaled"));
  EXPECT_NEAR(read.inertial.at("pelvis").mass / 11.3866583484875 - 1.0, 0.0, 1e-14);
  const std::array<double, 6>& i = read.inertial.at("pelvis").inertia;
  EXPECT_NEAR(i[0] / 0.118814541524064 - 1.0, 0.0, 1e-13);
  EXPECT_NEAR(i[1] / 0.118814541524064 - 1.0, 0.0, 1e-13);
  EXPECT_NEAR(i[2] / 0.0564256459240921 - 1.0, 0.0, 1e-13);
  EXPECT_TRUE(scaled.notes.empty());
  // The default rule stretches the mass distribution instead, and says where the two part.
  options.inertia = InertiaRule::Stretch;
  const ScaledMechanics stretched = scaleModelMechanics(parseOsimModel(model, "m"), options);
  const std::array<double, 6> j = readMechanics(parseOsimModel(stretched.text, "s")).inertial.at("pelvis").inertia;
  EXPECT_GT(std::abs(j[1] / i[1] - 1.0), 0.1);
  ASSERT_EQ(stretched.notes.size(), 1u);
  EXPECT_NE(stretched.notes[0].find("body 'pelvis' is scaled unequally (0.988697, 1.01947, 1.12645)"), std::string::npos)
      << stretched.notes[0];
}

TEST(ScaleTool, TheScaleToolsInertiaRuleAgreesWithTheStretchUnderEqualFactors) {
  // Equal factors, and without a subject mass (each mass follows its volume, s^3): both
  // rules give I s^5, products of inertia included.
  const std::array<double, 6> before{0.1028, 0.0871, 0.0579, 0.003, -0.002, 0.001};
  const std::string model = oneBodyModel(11.777, before);
  ModelScalingOptions options;
  options.bodies["pelvis"] = BodyScaling::factors(Eigen::Vector3d::Constant(1.07));
  for (const InertiaRule rule : {InertiaRule::Stretch, InertiaRule::ScaleTool}) {
    options.inertia = rule;
    const std::array<double, 6> i =
        readMechanics(parseOsimModel(scaleModelMechanics(parseOsimModel(model, "m"), options).text, "s")).inertial.at("pelvis").inertia;
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(i[k], before[k] * std::pow(1.07, 5), 1e-15) << k;
  }
  // Unequal factors: the products of inertia go by s_i s_j and the volume, as OpenSim scales them.
  options.bodies["pelvis"] = BodyScaling::factors({1.1, 0.9, 1.2});
  options.inertia = InertiaRule::ScaleTool;
  const std::array<double, 6> i =
      readMechanics(parseOsimModel(scaleModelMechanics(parseOsimModel(model, "m"), options).text, "s")).inertial.at("pelvis").inertia;
  const double volume = 1.1 * 0.9 * 1.2;
  EXPECT_NEAR(i[3], 0.003 * 1.1 * 0.9 * volume, 1e-15);
  EXPECT_NEAR(i[4], -0.002 * 1.1 * 1.2 * volume, 1e-15);
  EXPECT_NEAR(i[5], 0.001 * 0.9 * 1.2 * volume, 1e-15);
  // The cylinder along z (the smallest moment): Ixx = Iyy.
  EXPECT_NEAR(i[0], i[1], 1e-15);
  EXPECT_THROW(parseInertiaRule("cylinder"), InvalidArgumentError);
}

TEST(ScaleTool, InertiaFollowsTheStretchOfTheMassDistribution) {
  // A point-mass model of the body: masses m_i at r_i about the centre. Scaling every
  // r_i by diag(f) and every mass by g gives the inertia the rule must give.
  const std::vector<Eigen::Vector3d> r{{0.1, 0.02, -0.03}, {-0.05, 0.2, 0.01}, {0.03, -0.1, 0.07}, {-0.08, -0.12, -0.05}};
  const auto inertiaOf = [](const std::vector<Eigen::Vector3d>& points, double mass) {
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& p : points) inertia += mass * (p.squaredNorm() * Eigen::Matrix3d::Identity() - p * p.transpose());
    return inertia;
  };
  const Eigen::Vector3d f(1.2, 0.9, 1.05);
  std::vector<Eigen::Vector3d> stretched;
  for (const Eigen::Vector3d& p : r) stretched.push_back(f.cwiseProduct(p));
  const Eigen::Matrix3d before = inertiaOf(r, 2.0), truth = inertiaOf(stretched, 2.0 * 0.7);
  const std::string model = fmt::format(R"(<OpenSimDocument Version="40000"><Model name="m"><Ground name="ground"/>
<BodySet><objects><Body name="b"><mass>8</mass><mass_center>0 0 0</mass_center>
<inertia>{} {} {} {} {} {}</inertia></Body></objects></BodySet>
<JointSet><objects><WeldJoint name="w"><socket_parent_frame>/ground</socket_parent_frame>
<socket_child_frame>/bodyset/b</socket_child_frame></WeldJoint></objects></JointSet></Model></OpenSimDocument>)",
                                        before(0, 0), before(1, 1), before(2, 2), before(0, 1), before(0, 2), before(1, 2));
  ModelScalingOptions options;
  options.bodies["b"] = BodyScaling::factors(f);
  options.subject_mass = 8.0 * 0.7;
  const OsimMechanics scaled =
      readMechanics(parseOsimModel(scaleModelMechanics(parseOsimModel(model, "m"), options).text, "scaled"));
  const std::array<double, 6>& i = scaled.inertial.at("b").inertia;
  const double expected[] = {truth(0, 0), truth(1, 1), truth(2, 2), truth(0, 1), truth(0, 2), truth(1, 2)};
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(i[k], expected[k], 1e-14) << k;
  EXPECT_NEAR(scaled.inertial.at("b").mass, 5.6, 1e-14);
}

/// A two-body chain: ground -pin-> a -custom-> b, with a muscle from a to b.
std::string chainModel(const std::string& extra_path = "") {
  return R"(<OpenSimDocument Version="40000"><Model name="chain"><Ground name="ground"/>
<BodySet><objects>
<Body name="a"><mass>1</mass><mass_center>0 0 0</mass_center><inertia>1 1 1 0 0 0</inertia>
  <WrapObjectSet><objects><WrapCylinder name="cyl"><xyz_body_rotation>0 0 0</xyz_body_rotation>
  <translation>0.1 0 0</translation><radius>0.02</radius><length>0.1</length></WrapCylinder></objects></WrapObjectSet></Body>
<Body name="b"><mass>1</mass><mass_center>0 -0.1 0</mass_center><inertia>1 1 1 0 0 0</inertia></Body>
</objects></BodySet>
<JointSet><objects>
<PinJoint name="hip"><socket_parent_frame>/ground</socket_parent_frame><socket_child_frame>a_offset</socket_child_frame>
  <coordinates><Coordinate name="q1"><default_value>1.5707963267948966</default_value></Coordinate></coordinates>
  <frames><PhysicalOffsetFrame name="a_offset"><socket_parent>/bodyset/a</socket_parent>
  <translation>0 0.5 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame></frames></PinJoint>
<CustomJoint name="knee"><socket_parent_frame>a_offset2</socket_parent_frame><socket_child_frame>/bodyset/b</socket_child_frame>
  <coordinates><Coordinate name="q2"><default_value>0.3</default_value></Coordinate></coordinates>
  <frames><PhysicalOffsetFrame name="a_offset2"><socket_parent>/bodyset/a</socket_parent>
  <translation>0 -0.5 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame></frames>
  <SpatialTransform>
  <TransformAxis name="rotation1"><coordinates>q2</coordinates><axis>0 0 1</axis><LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction></TransformAxis>
  <TransformAxis name="rotation2"><coordinates></coordinates><axis>0 1 0</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
  <TransformAxis name="rotation3"><coordinates></coordinates><axis>1 0 0</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
  <TransformAxis name="translation1"><coordinates>q2</coordinates><axis>1 0 0</axis><LinearFunction name="function"><coefficients>0.1 0</coefficients></LinearFunction></TransformAxis>
  <TransformAxis name="translation2"><coordinates></coordinates><axis>0 1 0</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
  <TransformAxis name="translation3"><coordinates></coordinates><axis>0 0 1</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
  </SpatialTransform></CustomJoint>
</objects></JointSet>
<ForceSet><objects><Millard2012EquilibriumMuscle name="m">
<GeometryPath><PathPointSet><objects>
<PathPoint name="o"><socket_parent_frame>/bodyset/a</socket_parent_frame><location>0.1 0.2 0</location></PathPoint>
<PathPoint name="i"><socket_parent_frame>/bodyset/b</socket_parent_frame><location>0 -0.2 0</location></PathPoint>
</objects></PathPointSet>)" +
         extra_path + R"(</GeometryPath>
<optimal_fiber_length>0.1</optimal_fiber_length><tendon_slack_length>0.2</tendon_slack_length>
</Millard2012EquilibriumMuscle></objects></ForceSet></Model></OpenSimDocument>)";
}

TEST(Kinematics, PlacesAChainAsComputedByHand) {
  const OsimModel model = parseOsimModel(chainModel(), "chain");
  const OsimMechanics mechanics = readMechanics(model);
  const auto poses = bodyPoses(model, mechanics, model.coordinate_defaults);
  // The pin turns a's offset (0, 0.5, 0) by 90 degrees about z, so a's origin is at
  // R^T... computed: ground_X_a = R_z(90) * inverse(translate(0, 0.5, 0)).
  const Eigen::Vector3d a_origin = poses.at("a").translation();
  EXPECT_NEAR(a_origin.x(), 0.5, 1e-15);
  EXPECT_NEAR(a_origin.y(), 0.0, 1e-15);
  // b: from a's frame at (0, -0.5, 0), turned by 0.3 about z, then moved 0.03 along a's x.
  const Eigen::Vector3d b_in_a = Eigen::Vector3d(0.03, -0.5, 0.0);
  EXPECT_LT((poses.at("b").translation() - poses.at("a") * b_in_a).norm(), 1e-15);
  const Eigen::Matrix3d b_in_a_rotation = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT((poses.at("b").linear() - poses.at("a").linear() * b_in_a_rotation).norm(), 1e-15);
  // The muscle's length: from a's (0.1, 0.2) to b's (0, -0.2), by hand in a's frame.
  const Eigen::Vector3d insertion_in_a = b_in_a + b_in_a_rotation * Eigen::Vector3d(0, -0.2, 0);
  const double truth = (insertion_in_a - Eigen::Vector3d(0.1, 0.2, 0)).norm();
  const std::vector<MusculotendonLength> lengths = defaultPoseLengths(model, mechanics);
  ASSERT_EQ(lengths.size(), 1u);
  EXPECT_NEAR(lengths[0].length, truth, 1e-15);
}

TEST(Kinematics, MomentArmsAreMinusTheLengthsDerivativeAsComputedByHand) {
  const OsimModel model = parseOsimModel(chainModel(), "chain");
  const OsimMechanics mechanics = readMechanics(model);
  // The insertion in a's frame at knee angle q: (0.1 q + 0.2 sin q, -0.5 - 0.2 cos q, 0);
  // the origin (0.1, 0.2, 0); so dL/dq = (p - o) . p' / L.
  for (const double degrees : {-40.0, 0.0, 17.0, 60.0}) {
    const double q = degrees * M_PI / 180.0;
    const Eigen::Vector3d p(0.1 * q + 0.2 * std::sin(q), -0.5 - 0.2 * std::cos(q), 0.0);
    const Eigen::Vector3d dp(0.1 + 0.2 * std::cos(q), 0.2 * std::sin(q), 0.0);
    const Eigen::Vector3d d = p - Eigen::Vector3d(0.1, 0.2, 0.0);
    const PoseMeasurement measured =
        measurePose(model, mechanics, {fmt::format("q2={}", degrees)}, {"q2", "q1"});
    EXPECT_NEAR(measured.q.at("q2"), q, 1e-15) << "a rotational coordinate is given in degrees";
    EXPECT_NEAR(measured.lengths[0].length, d.norm(), 1e-15);
    // The central difference's rounding, 1e-16 L / h at h = 1e-6, is near 1e-10 m.
    EXPECT_NEAR(measured.moment_arms.at("q2")[0], -d.dot(dp) / d.norm(), 1e-9) << degrees;
    // The pin to ground moves both bodies alike: no moment arm.
    EXPECT_NEAR(measured.moment_arms.at("q1")[0], 0.0, 1e-9);
  }
}

TEST(Kinematics, APoseNamesTheCoordinateItCannotSet) {
  const OsimModel model = parseOsimModel(chainModel(), "chain");
  const OsimMechanics mechanics = readMechanics(model);
  ASSERT_EQ(mechanics.coordinates.size(), 2u);
  EXPECT_TRUE(mechanics.coordinates[0].rotational);
  EXPECT_TRUE(mechanics.coordinates[1].rotational) << "q2 drives the knee's rotation1 before its translation1";
  const auto message = [&](const std::vector<std::string>& pose, const std::vector<std::string>& arms = {}) {
    try {
      (void)measurePose(model, mechanics, pose, arms);
    } catch (const InvalidArgumentError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message({"q22=10"}), "--pose 'q22=10': the model has no coordinate 'q22'; did you mean 'q2'? (it has q1, q2)");
  EXPECT_EQ(message({"q2"}), "--pose 'q2': expected COORD=VALUE (degrees for a rotational coordinate, metres for a "
                             "translational one)");
  EXPECT_EQ(message({"q2=ten"}), "--pose 'q2=ten': the value is not a finite number");
  EXPECT_EQ(message({"q2=1", "q2=2"}), "--pose 'q2=2': coordinate 'q2' is named twice");
  EXPECT_EQ(message({}, {"knee"}), "--moment-arms: the model has no coordinate 'knee' (it has q1, q2)");
}

const char* kCylinderWrap =
    "<PathWrapSet><objects><PathWrap name=\"pw\"><wrap_object>cyl</wrap_object></PathWrap></objects></PathWrapSet>";

TEST(Kinematics, AWrappedPathRunsOverItsCylinder) {
  const OsimModel model = parseOsimModel(chainModel(kCylinderWrap), "wrapped");
  const OsimMechanics mechanics = readMechanics(model);
  const std::vector<MusculotendonLength> lengths = defaultPoseLengths(model, mechanics);
  ASSERT_TRUE(lengths[0].unsupported.empty()) << lengths[0].unsupported;
  ASSERT_EQ(lengths[0].wrapped, std::vector<std::string>{"cyl"});
  // By hand in a's frame: the origin (0.1, 0.2, 0) and the insertion on b, about the
  // cylinder's axis at (0.1, 0, z); the straight line would pass 1.2 mm from it.
  const Eigen::Vector3d insertion = Eigen::Vector3d(0.03, -0.5, 0.0) +
                                    Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) * Eigen::Vector3d(0, -0.2, 0);
  const Eigen::Vector3d centre(0.1, 0.0, 0.0);
  const auto by_hand = wrapOverCylinder(Eigen::Vector3d(0.1, 0.2, 0) - centre, insertion - centre, 0.02, 0.1, {});
  ASSERT_TRUE(by_hand);
  EXPECT_NEAR(lengths[0].length, by_hand->length, 1e-15);
  EXPECT_GT(lengths[0].length, (insertion - Eigen::Vector3d(0.1, 0.2, 0)).norm() + 1e-4);
  // Issue 31, item 7: a uniform factor on every body scales the wrapped length, and so the
  // fibre and tendon slack lengths, by exactly it.
  ModelScalingOptions options;
  options.bodies["a"] = options.bodies["b"] = BodyScaling::factors(Eigen::Vector3d::Constant(1.2));
  const ScaledMechanics scaled = scaleModelMechanics(model, options);
  EXPECT_TRUE(scaled.warnings.empty());
  ASSERT_TRUE(scaled.muscles[0].scaled);
  EXPECT_NEAR(scaled.muscles[0].length_after / scaled.muscles[0].length_before, 1.2, 1e-12);
  EXPECT_NEAR(*scaled.muscles[0].optimal_fiber_length_after, 0.12, 1e-12);
  EXPECT_NEAR(*scaled.muscles[0].tendon_slack_length_after, 0.24, 1e-12);
  const OsimModel out = parseOsimModel(scaled.text, "out");
  pugi::xml_node cylinder = out.document->child("OpenSimDocument").child("Model").child("BodySet").child("objects")
                                .child("Body").child("WrapObjectSet").child("objects").child("WrapCylinder");
  EXPECT_NEAR(std::stod(cylinder.child_value("radius")), 0.024, 1e-15);
  EXPECT_NEAR(std::stod(cylinder.child_value("length")), 0.12, 1e-15);
}

TEST(Kinematics, AnEllipsoidWrapScalesWithItsBodies) {
  std::string text = chainModel(kCylinderWrap);
  for (const auto& [from, to] :
       {std::pair<std::string, std::string>{"<WrapCylinder ", "<WrapEllipsoid "}, {"</WrapCylinder>", "</WrapEllipsoid>"},
        {"<radius>0.02</radius><length>0.1</length>", "<dimensions>0.02 0.03 0.05</dimensions>"}}) {
    text.replace(text.find(from), from.size(), to);
  }
  const OsimModel model = parseOsimModel(text, "ellipsoid");
  const std::vector<MusculotendonLength> lengths = defaultPoseLengths(model, readMechanics(model));
  ASSERT_EQ(lengths[0].wrapped, std::vector<std::string>{"cyl"}) << lengths[0].unsupported;
  ModelScalingOptions options;
  options.bodies["a"] = options.bodies["b"] = BodyScaling::factors(Eigen::Vector3d::Constant(0.9));
  const ScaledMechanics scaled = scaleModelMechanics(model, options);
  ASSERT_TRUE(scaled.muscles[0].scaled);
  EXPECT_NEAR(scaled.muscles[0].length_after / scaled.muscles[0].length_before, 0.9, 1e-9);
}

TEST(Kinematics, AWrapKeepsToItsRangeOfPathPoints) {
  // range 2 2: no segment of the path lies between point 2 and point 2, so nothing wraps.
  std::string text = chainModel(kCylinderWrap);
  text.replace(text.find("</wrap_object>"), 14, "</wrap_object><range>2 2</range>");
  const OsimModel model = parseOsimModel(text, "ranged");
  const std::vector<MusculotendonLength> lengths = defaultPoseLengths(model, readMechanics(model));
  EXPECT_TRUE(lengths[0].wrapped.empty());
  const Eigen::Vector3d insertion = Eigen::Vector3d(0.03, -0.5, 0.0) +
                                    Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) * Eigen::Vector3d(0, -0.2, 0);
  EXPECT_NEAR(lengths[0].length, (insertion - Eigen::Vector3d(0.1, 0.2, 0)).norm(), 1e-15);
}

TEST(Kinematics, AWrapThatCannotBeComputedLeavesItsMuscleUnscaledWithAWarning) {
  std::string text = chainModel(kCylinderWrap);
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"<WrapCylinder ", "<WrapCylinderObst "},
                                 {"</WrapCylinder>", "</WrapCylinderObst>"}}) {
    text.replace(text.find(from), from.size(), to);
  }
  const OsimModel model = parseOsimModel(text, "wrapped");
  const std::vector<MusculotendonLength> lengths = defaultPoseLengths(model, readMechanics(model));
  EXPECT_TRUE(std::isnan(lengths[0].length));
  EXPECT_NE(lengths[0].unsupported.find("wraps over 'cyl', a WrapCylinderObst (wrapped:4)"), std::string::npos)
      << lengths[0].unsupported;
  ModelScalingOptions options;
  options.bodies["a"] = BodyScaling::factors(Eigen::Vector3d::Constant(1.2));
  const ScaledMechanics scaled = scaleModelMechanics(model, options);
  // Two warnings: the muscle left unscaled, and the object whose size cannot be scaled.
  ASSERT_EQ(scaled.warnings.size(), 2u);
  EXPECT_NE(scaled.warnings[0].message.find("wrap object 'cyl' on 'a' is a WrapCylinderObst, whose size is not scaled"),
            std::string::npos)
      << scaled.warnings[0].message;
  EXPECT_NE(scaled.warnings[1].message.find("muscle 'm' is left unscaled: its path wraps over 'cyl'"), std::string::npos)
      << scaled.warnings[1].message;
  EXPECT_EQ(scaled.warnings[0].code, "osim.wrap_size_unscaled");
  EXPECT_EQ(scaled.warnings[1].code, "osim.muscle_unscaled");
  EXPECT_EQ(scaled.warnings[1].severity, Severity::High);
  EXPECT_FALSE(scaled.muscles[0].scaled);
  EXPECT_DOUBLE_EQ(*scaled.muscles[0].optimal_fiber_length_after, 0.1);
}

TEST(Kinematics, AQuadrantIsReadAsOpenSimReadsItAndAnUnknownOneNamesItsObject) {
  // Rajagopal2015's BF_at_gastroc_r is held to quadrant "y": OpenSim reads it as "+y".
  const auto lengthWith = [](const std::string& quadrant) {
    std::string text = chainModel(kCylinderWrap);
    text.replace(text.find("<radius>0.02</radius>"), 21, "<quadrant>" + quadrant + "</quadrant><radius>0.02</radius>");
    const OsimModel model = parseOsimModel(text, "held");
    return defaultPoseLengths(model, readMechanics(model))[0].length;
  };
  EXPECT_DOUBLE_EQ(lengthWith("y"), lengthWith("+y"));
  EXPECT_DOUBLE_EQ(lengthWith("Y"), lengthWith("+y"));
  EXPECT_DOUBLE_EQ(lengthWith("-X"), lengthWith("-x"));
  EXPECT_DOUBLE_EQ(lengthWith("X"), lengthWith("+x"));
  // The quadrant matters here, so the test would see it misread: -y wraps the other way.
  EXPECT_DOUBLE_EQ(lengthWith("x"), lengthWith("+x"));
  // The quadrant matters here, so a misread would show: held to +x, the path goes the long
  // way round, 0.63 mm longer than the free wrap that -x and all give.
  EXPECT_GT(lengthWith("x") - lengthWith("-x"), 5e-4);
  EXPECT_DOUBLE_EQ(lengthWith("-x"), lengthWith("all"));
  try {
    lengthWith("up");
    FAIL() << "quadrant 'up' was accepted";
  } catch (const InvalidArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("held:4: WrapCylinder 'cyl': wrap quadrant 'up' is not one of"), std::string::npos)
        << e.what();
  }
}

TEST(Kinematics, AJointThatCannotBeEvaluatedIsAnErrorNamingIt) {
  std::string model = chainModel();
  model.replace(model.find("<PinJoint name=\"hip\">"), 21, "<EllipsoidJoint name=\"hip\">");
  model.replace(model.find("</PinJoint>"), 11, "</EllipsoidJoint>");
  const OsimModel parsed = parseOsimModel(model, "chain");
  try {
    defaultPoseLengths(parsed, readMechanics(parsed));
    FAIL() << "an EllipsoidJoint was evaluated";
  } catch (const InvalidArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("chain: joint 'hip' (line 9): a EllipsoidJoint cannot be evaluated"), std::string::npos)
        << e.what();
  }
}

TEST(ScaleTool, ContactGeometryGoesWithItsBody) {
  std::string text = chainModel();
  text.replace(text.find("<ForceSet>"), 10,
               "<ContactGeometrySet><objects><ContactSphere name=\"heel\"><socket_frame>/bodyset/b</socket_frame>"
               "<location>0.01 -0.3 0.02</location><orientation>0 0 0</orientation><radius>0.03</radius>"
               "</ContactSphere></objects></ContactGeometrySet><ForceSet>");
  ModelScalingOptions options;
  options.bodies["b"] = BodyScaling::factors(Eigen::Vector3d(1.1, 0.9, 1.0));
  const OsimModel out = parseOsimModel(scaleModelMechanics(parseOsimModel(text, "contact"), options).text, "out");
  const pugi::xml_node sphere =
      out.document->child("OpenSimDocument").child("Model").child("ContactGeometrySet").child("objects").child("ContactSphere");
  std::istringstream location(sphere.child_value("location"));
  Eigen::Vector3d at;
  location >> at.x() >> at.y() >> at.z();
  EXPECT_LT((at - Eigen::Vector3d(0.011, -0.27, 0.02)).norm(), 1e-15);
  EXPECT_NEAR(std::stod(sphere.child_value("radius")), 0.03, 1e-15);  // the mean factor is 1
}

TEST(ScaleTool, RefusesWhatIsNotAScale) {
  ModelScalingOptions options;
  options.bodies["tibia_rr"] = BodyScaling::factors(Eigen::Vector3d::Ones());
  EXPECT_THROW(scaleModelMechanics(gait2392(), options), InvalidArgumentError);
  options.bodies = {{"tibia_r", BodyScaling::factors(Eigen::Vector3d(1.0, 0.0, 1.0))}};
  EXPECT_THROW(scaleModelMechanics(gait2392(), options), InvalidArgumentError);
  options.bodies = {{"tibia_r", BodyScaling::factors(Eigen::Vector3d(1.0, NAN, 1.0))}};
  EXPECT_THROW(scaleModelMechanics(gait2392(), options), InvalidArgumentError);
  options.bodies = {{"tibia_r", BodyScaling::factors(Eigen::Vector3d::Ones())}};
  options.subject_mass = -70.0;
  EXPECT_THROW(scaleModelMechanics(gait2392(), options), InvalidArgumentError);
}

}  // namespace
}  // namespace osteoscale
