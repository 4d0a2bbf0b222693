#include "osteoscale/models/models.h"
#include "osteoscale/report/report.h"
#include "osteoscale/scaling/scaling.h"
#include "report/json_documents.h"
#include "test_support.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

namespace osteoscale {
namespace {

const char* kAtlas =
    "# unit: m\n"
    "muscle,body,origin_x,origin_y,origin_z,insertion_x,insertion_y,insertion_z,insertion_body,n_path_points\n"
    "vas_lat_r,femur_r,0.0048,-0.1854,0.0349,0.0599557,0.0195864,0.0165,tibia_r,5\n"
    "soleus_r,tibia_r,-0.0024,-0.1533,0.0071,0,0.031,-0.0053,calcn_r,2\n"
    "tib_post_r,tibia_r,-0.0094,-0.1348,0.0019,0.01,-0.2,0.002,tibia_r,4\n";

/// A mapping with a known transform and a small, sensible error model.
BoneMapping mappingOf(const SimilarityTransform& transform) {
  Eigen::Matrix3Xd x = Eigen::Matrix3Xd::Random(3, 8) * 100.0;
  const FitResult fit = fitSimilarity(x, transform.apply(x) + Eigen::Matrix3Xd::Random(3, 8), Eigen::VectorXd::Ones(8));
  BoneMapping m = BoneMapping::fromFit(fit);
  m.transform = transform;
  m.mirrored = transform.determinant() < 0.0;
  return m;
}

TEST(AtlasCsv, ReadsTheGait2392Columns) {
  const AtlasTable table = parseAtlasCsv(kAtlas, "atlas.csv");
  EXPECT_EQ(table.file_unit, LengthUnit::Metre);
  ASSERT_EQ(table.muscles.size(), 3u);
  const AtlasMuscle& vas = table.muscles[0];
  EXPECT_EQ(vas.name, "vas_lat_r");
  ASSERT_EQ(vas.points.size(), 2u);
  EXPECT_EQ(vas.points[0].role, "origin");
  EXPECT_EQ(vas.points[0].body, "femur_r");
  EXPECT_NEAR((vas.points[0].position - Eigen::Vector3d(4.8, -185.4, 34.9)).norm(), 0.0, 1e-9);
  EXPECT_EQ(vas.points[1].body, "tibia_r");
  EXPECT_EQ(table.extra_columns, std::vector<std::string>{"n_path_points"});
  EXPECT_EQ(vas.extra_values, std::vector<std::string>{"5"});
}

TEST(AtlasCsv, ViaPointsAreOptional) {
  const AtlasTable table = parseAtlasCsv(
      "muscle,body,origin_x,origin_y,origin_z,insertion_x,insertion_y,insertion_z,insertion_body,via1_x,via1_y,via1_z,"
      "via1_body\n"
      "a,femur_r,1,2,3,4,5,6,tibia_r,7,8,9,femur_r\n"
      "b,femur_r,1,2,3,4,5,6,tibia_r,,,,\n",
      "v.csv");
  EXPECT_EQ(table.via_points, 1u);
  ASSERT_EQ(table.muscles[0].points.size(), 3u);
  EXPECT_EQ(table.muscles[0].points[1].role, "via1");
  EXPECT_EQ(table.muscles[1].points.size(), 2u);
}

TEST(AtlasCsv, MalformedTablesNameFileLineMuscleAndColumn) {
  EXPECT_THROW_WITH(parseAtlasCsv("muscle,body,origin_x\n", "a.csv"), ParseError, "a.csv:1: the atlas header has no 'origin_y'");
  EXPECT_THROW_WITH(parseAtlasCsv("muscle,body,origin_x,origin_y,origin_z,insertion_x,insertion_y,insertion_z,insertion_body\n"
                                  "m,femur_r,1,nan,3,4,5,6,tibia_r\n",
                                  "a.csv"),
                    ParseError, "a.csv:2: muscle 'm': origin_y is not finite: 'nan'");
  EXPECT_THROW_WITH(parseAtlasCsv("muscle,body,origin_x,origin_y,origin_z,insertion_x,insertion_y,insertion_z,insertion_body\n"
                                  "m,,1,2,3,4,5,6,tibia_r\n",
                                  "a.csv"),
                    ParseError, "a.csv:2: muscle 'm': origin has no body");
  EXPECT_THROW_WITH(parseAtlasCsv("muscle,body,origin_x,origin_y,origin_z,insertion_x,insertion_y,insertion_z,insertion_body\n"
                                  "m,f,1,2,3,4,5,6,t\nm,f,1,2,3,4,5,6,t\n",
                                  "a.csv"),
                    ParseError, "a.csv:3: duplicate muscle 'm' (first on line 2)");
  EXPECT_THROW_WITH(parseAtlasCsv("", "a.csv"), ParseError, "no header line");
}

// Two bones with very different transforms: every point must follow its own bone.
TEST(ScaleAtlas, EachPointFollowsItsOwnBone) {
  SimilarityTransform femur;
  femur.scale = 1.3;
  femur.rotation = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  femur.translation = Eigen::Vector3d(500.0, 0.0, 0.0);
  SimilarityTransform tibia;
  tibia.scale = 0.7;
  tibia.rotation = Eigen::AngleAxisd(-2.0, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  tibia.translation = Eigen::Vector3d(0.0, -300.0, 40.0);
  const AtlasTable table = parseAtlasCsv(kAtlas, "atlas.csv");
  ScalingOptions options;
  options.keep_unmapped = true;  // calcn_r has no fit
  const ScaledAtlas scaled = scaleAtlas(table, {{"femur_r", mappingOf(femur)}, {"tibia_r", mappingOf(tibia)}}, options);
  for (std::size_t m = 0; m < table.muscles.size(); ++m) {
    for (std::size_t p = 0; p < table.muscles[m].points.size(); ++p) {
      const AtlasPoint& in = table.muscles[m].points[p];
      const ScaledPoint& out = scaled.muscles[m].points[p];
      if (in.body == "calcn_r") {
        EXPECT_FALSE(out.mapped);
        EXPECT_TRUE(std::isnan(out.predicted_tre));
        continue;
      }
      const SimilarityTransform& t = in.body == "femur_r" ? femur : tibia;
      EXPECT_LT((out.subject - t.apply(in.position)).norm(), 1e-9) << table.muscles[m].name << " " << in.role;
      EXPECT_TRUE(out.mapped);
      EXPECT_GT(out.predicted_tre, 0.0);
    }
  }
  // tib_post_r lies on one bone: its length scales by that bone's s.
  EXPECT_NEAR(scaled.muscles[2].subject_length / scaled.muscles[2].specimen_length, 0.7, 1e-12);
  EXPECT_TRUE(std::isnan(scaled.muscles[0].specimen_length));  // across the knee: posture-dependent
  EXPECT_FALSE(scaled.muscles[1].mapped);
}

TEST(ScaleAtlas, AnAtlasReadInTheWrongUnitIsAWarningNamingIt) {
  const std::string metres = kAtlas;
  const std::string no_unit = metres.substr(metres.find('\n') + 1);
  const BoneMapping tibia = mappingOf(SimilarityTransform{});
  ScalingOptions options;
  options.keep_unmapped = true;
  const ScaledAtlas right = scaleAtlas(parseAtlasCsv(kAtlas, "atlas.csv"), {{"tibia_r", tibia}}, options);
  EXPECT_FALSE(hasWarning(right.warnings, WarningCode::AtlasPointsSpread));
  const ScaledAtlas wrong =
      scaleAtlas(parseAtlasCsv(no_unit, "atlas.csv", LengthUnit::Millimetre), {{"tibia_r", tibia}}, options);
  const auto found = std::find_if(wrong.warnings.begin(), wrong.warnings.end(),
                                  [](const Warning& w) { return w.code == "atlas.points_spread"; });
  ASSERT_NE(found, wrong.warnings.end());
  const std::string& warning = found->message;
  EXPECT_EQ(found->severity, Severity::High);
  EXPECT_NE(warning.find("the 4 atlas points on 'tibia_r' spread 0.08698 mm"), std::string::npos) << warning;
  EXPECT_NE(warning.find("as between m and mm"), std::string::npos) << warning;
  EXPECT_NE(warning.find("--units"), std::string::npos) << warning;
}

TEST(ScaleAtlas, PointsOnABoneWithoutAFitAreLeftOutOrKeptAndTheWarningCountsThem) {
  const AtlasTable table = parseAtlasCsv(kAtlas, "atlas.csv");
  const ScaledAtlas omitted = scaleAtlas(table, {{"tibia_r", mappingOf({})}});
  ASSERT_EQ(omitted.warnings.size(), 2u);
  EXPECT_EQ(omitted.warnings[0].message, "no fit for bone 'calcn_r': its 1 point(s) of 1 muscle(s) (soleus_r) are left out; fit "
                                 "that bone too, or keep them unmapped (--keep-unmapped, keep_unmapped)");
  EXPECT_NE(omitted.warnings[1].message.find("'femur_r': its 1 point(s) of 1 muscle(s) (vas_lat_r)"), std::string::npos);
  EXPECT_EQ(omitted.warnings[0].code, "atlas.bone_unfitted");
  const ScaledPoint& origin = omitted.muscles[0].points.front();  // vas_lat_r's, on the femur
  EXPECT_TRUE(origin.omitted);
  EXPECT_EQ(origin.frame(), "omitted");
  EXPECT_EQ(omitted.muscles[0].points.back().frame(), "subject");  // its tibia insertion is mapped
  const std::string csv = formatScaledAtlasCsv(omitted, LengthUnit::Millimetre);
  EXPECT_NE(csv.find("\nvas_lat_r,,,,femur_r,omitted,"), std::string::npos) << csv;

  ScalingOptions keep;
  keep.keep_unmapped = true;
  const ScaledAtlas kept = scaleAtlas(table, {{"tibia_r", mappingOf({})}}, keep);
  EXPECT_EQ(kept.muscles[0].points.front().frame(), "atlas femur_r");
  // Kept as asked: a note, no longer a warning.
  ASSERT_EQ(kept.notes.size(), 2u);
  EXPECT_NE(kept.notes[1].find("kept unmapped, in the atlas frame of that bone"), std::string::npos);
  EXPECT_TRUE(kept.warnings.empty());
  EXPECT_NE(formatScaledAtlasCsv(kept, LengthUnit::Millimetre).find("\nvas_lat_r,4.8,-185.4,34.9,femur_r,atlas femur_r,"),
            std::string::npos);
  const nlohmann::json json = scaledAtlasToJson(kept);
  EXPECT_EQ(json.at("points")[0].at("frame"), "atlas femur_r");
  EXPECT_TRUE(json.at("points")[0].at("subject").is_null());
  EXPECT_EQ(json.at("points")[1].at("frame"), "subject");

  ScalingOptions only;
  only.only_fitted = true;
  EXPECT_EQ(scaleAtlas(table, {{"femur_r", mappingOf({})}}, only).muscles.size(), 1u);
}

TEST(ScaleAtlas, TheScaledTableReadsAgainAsAnAtlas) {
  const AtlasTable table = parseAtlasCsv(kAtlas, "atlas.csv");
  SimilarityTransform t;
  t.scale = 1.1;
  t.translation = Eigen::Vector3d(1, 2, 3);
  ScalingOptions keep;
  keep.keep_unmapped = true;
  const ScaledAtlas scaled = scaleAtlas(table, {{"tibia_r", mappingOf(t)}}, keep);
  const AtlasTable again = parseAtlasCsv(formatScaledAtlasCsv(scaled, LengthUnit::Millimetre), "again.csv");
  ASSERT_EQ(again.muscles.size(), table.muscles.size());
  for (std::size_t m = 0; m < table.muscles.size(); ++m) {
    for (std::size_t p = 0; p < table.muscles[m].points.size(); ++p) {
      EXPECT_LT((again.muscles[m].points[p].position - scaled.muscles[m].points[p].subject).norm(), 1e-6);
      EXPECT_EQ(again.muscles[m].points[p].body, scaled.muscles[m].points[p].subject_body);
    }
  }
}

// A table that left points out, read again: those points stay omitted through a second
// scaling (study d's atlas is such a table), and the frame columns are written afresh,
// not passed through as extra columns.
TEST(ScaleAtlas, OmittedPointsOfAScaledTableStayOmittedWhenItIsScaledAgain) {
  const ScaledAtlas first = scaleAtlas(parseAtlasCsv(kAtlas, "atlas.csv"), {{"tibia_r", mappingOf({})}});
  const AtlasTable again = parseAtlasCsv(formatScaledAtlasCsv(first, LengthUnit::Millimetre), "again.csv");
  EXPECT_TRUE(again.muscles[0].points.front().omitted);  // vas_lat_r's femoral origin
  EXPECT_FALSE(again.muscles[0].points.back().omitted);
  EXPECT_EQ(std::count(again.extra_columns.begin(), again.extra_columns.end(), "origin_frame"), 0);
  SimilarityTransform t;
  t.scale = 0.9;
  const ScaledAtlas second = scaleAtlas(again, {{"tibia_r", mappingOf(t)}});
  EXPECT_TRUE(second.muscles[0].points.front().omitted);
  EXPECT_FALSE(second.muscles[0].points.front().mapped);
  EXPECT_LT((second.muscles[0].points.back().subject - 0.9 * first.muscles[0].points.back().subject).norm(), 1e-5);
  // No warning counts them again: the first scaling did.
  for (const Warning& warning : second.warnings) {
    EXPECT_EQ(warning.message.find("femur_r"), std::string::npos) << warning.message;
  }
  const std::string csv = formatScaledAtlasCsv(second, LengthUnit::Millimetre);
  EXPECT_NE(csv.find("\nvas_lat_r,,,,femur_r,omitted,"), std::string::npos) << csv;
  const std::string header = csv.substr(csv.find("muscle,"), csv.find('\n', csv.find("muscle,")) - csv.find("muscle,"));
  EXPECT_EQ(header.find("origin_frame"), header.rfind("origin_frame")) << header;
}

// An affine model whose linear part mirrors (det < 0) relabels as a mirrored similarity
// does, and its points go through the affine map, not the similarity beside it.
TEST(ScaleAtlas, AMirroringAffineModelRelabelsAndMapsThroughItself) {
  const AtlasTable table = parseAtlasCsv(kAtlas, "atlas.csv");
  Eigen::Matrix3Xd x(3, 6);
  x << 0, 40, 0, 0, 25, 10,  //
      0, 0, 30, 0, 10, 20,   //
      0, 0, 0, 300, 150, 60;
  Eigen::Matrix<double, 3, 4> truth;
  truth << -1.1, 0.05, 0, 10,  //
      0, 0.9, 0, -5,           //
      0, 0.1, 1.05, 2;
  LandmarkPairs pairs;
  pairs.source = x;
  pairs.target = (truth.leftCols<3>() * x).colwise() + truth.col(3);
  pairs.weights = Eigen::VectorXd::Ones(6);
  pairs.names = {"a", "b", "c", "d", "e", "f"};
  BoneMapping m = mappingOf({});  // a proper similarity beside it
  m.model = fitAffine(pairs, ReflectionMode::Allow);
  m.mirrored = m.model.mirrored();
  ASSERT_TRUE(m.mirrored);
  const ScaledAtlas scaled = scaleAtlas(table, {{"tibia_r", m}});
  const ScaledMuscle& soleus = scaled.muscles[1];
  EXPECT_EQ(soleus.subject_name, "soleus_l");
  const ScaledPoint& origin = soleus.points.front();
  EXPECT_EQ(origin.subject_body, "tibia_l");
  const Eigen::Vector3d expected = truth.leftCols<3>() * origin.specimen + truth.col(3);
  EXPECT_LT((origin.subject - expected).norm(), 1e-9);
}

TEST(ScaleAtlas, AMirrorSwapsSideLabels) {
  SimilarityTransform mirror;
  mirror.rotation = reflectionMatrix(MirrorPlane::Z);
  const AtlasTable table = parseAtlasCsv(kAtlas, "atlas.csv");
  ScalingOptions options;
  options.keep_unmapped = true;
  const ScaledAtlas scaled = scaleAtlas(table, {{"tibia_r", mappingOf(mirror)}, {"femur_r", mappingOf(mirror)}}, options);
  EXPECT_EQ(scaled.muscles[0].subject_name, "vas_lat_l");
  EXPECT_EQ(scaled.muscles[0].points[0].subject_body, "femur_l");
  EXPECT_EQ(scaled.muscles[2].subject_name, "tib_post_l");
  // soleus_r: the tibia mirrors, calcn_r is unmapped: all mapped bones mirror, so it is relabelled.
  EXPECT_EQ(scaled.muscles[1].subject_name, "soleus_l");
  // Its unmapped calcaneus point is on the left calcaneus, but the atlas has no soleus_l
  // to give its coordinates there, and calcn_r's would be the other side's: left out.
  EXPECT_EQ(scaled.muscles[1].points[1].subject_body, "calcn_l");
  EXPECT_EQ(scaled.muscles[1].points[1].frame(), "omitted");
  EXPECT_THAT(messagesOf(scaled.warnings), ::testing::Contains(::testing::HasSubstr(
                                   "1 unmapped point(s) of mirrored muscles are left out: the atlas has no counterpart")));
  const std::string csv = formatScaledAtlasCsv(scaled, LengthUnit::Millimetre);
  EXPECT_NE(csv.find(",femur_l,subject,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("\nvas_lat_l,"), std::string::npos) << csv;
  EXPECT_EQ(csv.find("atlas calcn_r"), std::string::npos) << csv;
}

// An atlas of both sides whose left and right differ (as a real cadaver's do): a right
// muscle mirrored onto the left takes its unmapped points from the atlas's own left
// muscle, never the right's coordinates, and the left muscle is not listed a second time.
TEST(ScaleAtlas, AMirroredMusclesUnmappedPointsAreItsOwnSidesAndNoMuscleIsListedTwice) {
  const AtlasTable table = parseAtlasCsv(
      "# unit: mm\n"
      "muscle,body,origin_x,origin_y,origin_z,insertion_x,insertion_y,insertion_z,insertion_body,n_path_points\n"
      "semimem_r,pelvis,-119.2,-97.5,71.5,-27.0,-47.7,-19.6,tibia_r,3\n"
      "semimem_l,pelvis,-117.0,-96.0,-69.0,-26.0,-47.0,18.0,tibia_l,3\n"
      "gasmed_r,femur_r,-19.0,-392.9,-23.5,0.0,31.0,-5.3,calcn_r,3\n"
      "gasmed_l,femur_l,-18.0,-390.0,22.0,1.0,30.0,6.0,calcn_l,3\n",
      "both_sides.csv");
  SimilarityTransform mirror;
  mirror.rotation = reflectionMatrix(MirrorPlane::Z);
  ScalingOptions options;
  options.keep_unmapped = true;
  options.only_fitted = false;
  const ScaledAtlas scaled = scaleAtlas(table, {{"tibia_r", mappingOf(mirror)}, {"femur_r", mappingOf(mirror)}}, options);
  std::map<std::string, int> listed;
  for (const ScaledMuscle& m : scaled.muscles) ++listed[m.subject_name];
  EXPECT_EQ(listed, (std::map<std::string, int>{{"gasmed_l", 1}, {"semimem_l", 1}}));
  const auto muscle = [&](const std::string& name) -> const ScaledMuscle& {
    return *std::find_if(scaled.muscles.begin(), scaled.muscles.end(),
                         [&](const ScaledMuscle& m) { return m.subject_name == name; });
  };
  // semimem_l, mapped from semimem_r: the pelvis origin is the atlas's left one (z = -69).
  const ScaledPoint& semimem_origin = muscle("semimem_l").points.front();
  EXPECT_EQ(muscle("semimem_l").specimen_name, "semimem_r");
  EXPECT_FALSE(semimem_origin.mapped);
  EXPECT_EQ(semimem_origin.subject_body, "pelvis");
  EXPECT_EQ(semimem_origin.subject, Eigen::Vector3d(-117.0, -96.0, -69.0));
  EXPECT_EQ(semimem_origin.frame(), "atlas pelvis");
  // gasmed_l, mapped from gasmed_r: the insertion on the left calcaneus is the atlas's own.
  const ScaledPoint& gasmed_insertion = muscle("gasmed_l").points.back();
  EXPECT_EQ(gasmed_insertion.subject_body, "calcn_l");
  EXPECT_EQ(gasmed_insertion.subject, Eigen::Vector3d(1.0, 30.0, 6.0));
  EXPECT_EQ(gasmed_insertion.frame(), "atlas calcn_l");
  const std::string csv = formatScaledAtlasCsv(scaled, LengthUnit::Millimetre);
  EXPECT_EQ(csv.find("71.5"), std::string::npos) << "a right coordinate on the left: " << csv;
  // The unfitted bones' points are counted as the atlas has them (they said 0 on a mirror).
  const std::vector<std::string> unfitted = options.keep_unmapped ? scaled.notes : messagesOf(scaled.warnings);
  EXPECT_THAT(unfitted, ::testing::Contains(::testing::HasSubstr("no fit for bone 'pelvis': its 1 point(s) of 1 muscle(s)")));
  EXPECT_THAT(unfitted, ::testing::Contains(::testing::HasSubstr("no fit for bone 'calcn_r': its 1 point(s) of 1 muscle(s)")));
}

TEST(ScaleAtlas, MixedMirrorsKeepTheNameAndWarn) {
  SimilarityTransform mirror;
  mirror.rotation = reflectionMatrix(MirrorPlane::Z);
  const AtlasTable table = parseAtlasCsv(kAtlas, "atlas.csv");
  ScalingOptions options;
  options.keep_unmapped = true;
  const ScaledAtlas scaled = scaleAtlas(table, {{"tibia_r", mappingOf(mirror)}, {"femur_r", mappingOf({})}}, options);
  EXPECT_EQ(scaled.muscles[0].subject_name, "vas_lat_r");
  ASSERT_FALSE(scaled.warnings.empty());
  EXPECT_NE(scaled.warnings.front().message.find("spans a mirrored and an unmirrored bone"), std::string::npos);
}

TEST(SideLabels, SwapWholeTokensKeepingCase) {
  const SideLabels labels;
  EXPECT_EQ(labels.swap("glut_med1_r"), "glut_med1_l");
  EXPECT_EQ(labels.swap("R.Knee.Lat"), "L.Knee.Lat");
  EXPECT_EQ(labels.swap("Right thigh"), "Left thigh");
  EXPECT_EQ(labels.swap("LEFT-leg"), "RIGHT-leg");
  EXPECT_EQ(labels.swap("rectus_femoris"), "rectus_femoris");  // 'r' inside a word is not a side
  EXPECT_EQ(SideLabels::parse("dx:sx").swap("tibia_dx"), "tibia_sx");
  EXPECT_THROW_WITH(SideLabels::parse("r-l"), InvalidArgumentError, "each pair must read a:b");
}

TEST(ScaledAtlasJson, ListsEveryPoint) {
  const AtlasTable table = parseAtlasCsv(kAtlas, "atlas.csv");
  ScalingOptions options;
  options.keep_unmapped = true;
  const nlohmann::json j = scaledAtlasToJson(scaleAtlas(table, {{"tibia_r", mappingOf({})}}, options));
  ASSERT_EQ(j.at("points").size(), 6u);
  const auto& p = j.at("points")[1];
  for (const char* key : {"muscle", "role", "body", "specimen", "subject", "predicted_tre"}) EXPECT_TRUE(p.contains(key)) << key;
  EXPECT_EQ(p.at("role"), "insertion");
  EXPECT_TRUE(j.at("points")[0].at("subject").is_null());  // femur_r: unmapped
}

}  // namespace
}  // namespace osteoscale
