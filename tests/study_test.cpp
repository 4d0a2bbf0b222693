#include "osteoscale/meshio/mesh.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/opensim/opensim.h"
#include "osteoscale/pipeline/pipeline.h"
#include "osteoscale/report/report.h"
#include "osteoscale/scaling/scaling.h"
#include "osteoscale/report/study_report.h"
#include "osteoscale/pipeline/study.h"
#include "report/json_documents.h"
#include "test_support.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

namespace osteoscale {
namespace {

namespace fs = std::filesystem;
const fs::path kStudies = fs::path(OSTEOSCALE_SPECIMENS) / "studies";

std::string slurp(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// Study c's truth, y = s R x + v in mm, read from truth.json and applied by Eigen here:
/// not through osteoscale's fit reader, so that a fault shared by it and the tool that
/// made the subject (mesh transform, landmarks transform) cannot cancel out.
std::function<Eigen::Vector3d(const Eigen::Vector3d&)> knownTruth() {
  const nlohmann::json truth =
      nlohmann::json::parse(slurp(fs::path(OSTEOSCALE_SPECIMENS) / "known-truth" / "truth.json"));
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  for (int r = 0; r < 3; ++r) {
    translation(r) = truth.at("translation").at(r).get<double>();
    for (int c = 0; c < 3; ++c) rotation(r, c) = truth.at("rotation").at(r).at(c).get<double>();
  }
  const double scale = truth.at("scale").get<double>();
  return [=](const Eigen::Vector3d& x) -> Eigen::Vector3d { return scale * (rotation * x) + translation; };
}

class Pipeline : public ::testing::Test {
 protected:
  void SetUp() override {
    ::unsetenv("DISPLAY");
    dir_ = fs::temp_directory_path() / ("osteoscale-study-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  /// A copy of a bundled study file, with @p replace applied, next to the original so
  /// that its relative paths still resolve.
  fs::path variant(const std::string& name, const std::string& from, const std::string& to) {
    std::string text = slurp(kStudies / name);
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
    const fs::path path = kStudies / (".test-" + std::to_string(::getpid()) + "-" + name);
    std::ofstream(path) << text;
    written_.push_back(path);
    return path;
  }
  ~Pipeline() override {
    for (const fs::path& p : written_) fs::remove(p);
  }
  fs::path dir_;
  std::vector<fs::path> written_;
};

// Known truth (study c): the subject is the specimen under a stated similarity with
// 1 mm noise on its landmarks. Criterion: every mapped attachment lies within 3 x its
// predicted TRE of the truth, and the RMS of error / predicted TRE is between 0.3 and 2.
TEST_F(Pipeline, KnownTruthAttachmentErrorsLieWithinThePredictedTreEnvelope) {
  const Study study = readStudy(kStudies / "c-known-truth.toml");
  RunOptions options;
  options.output = dir_ / "c";
  options.render = false;
  const RunResult result = runStudy(study, options);
  const auto truth = knownTruth();
  const nlohmann::json scaled = nlohmann::json::parse(slurp(dir_ / "c" / "atlas" / "scaled.json"));
  double sum_ratio2 = 0.0;
  int mapped = 0;
  for (const auto& point : scaled.at("points")) {
    if (!point.at("mapped").get<bool>()) continue;
    const Eigen::Vector3d specimen(point["specimen"][0], point["specimen"][1], point["specimen"][2]);
    const Eigen::Vector3d subject(point["subject"][0], point["subject"][1], point["subject"][2]);
    const double error = (subject - truth(specimen)).norm();
    const double tre = point.at("predicted_tre").get<double>();
    EXPECT_LT(error, 3.0 * tre) << point.at("muscle") << " " << point.at("role");
    sum_ratio2 += (error / tre) * (error / tre);
    ++mapped;
  }
  EXPECT_EQ(mapped, 47);  // the tibia's and the femur's attachment points
  const double rms_ratio = std::sqrt(sum_ratio2 / mapped);
  EXPECT_GT(rms_ratio, 0.3);
  EXPECT_LT(rms_ratio, 2.0);
  // The scale is recovered to within the noise.
  const nlohmann::json tibia = nlohmann::json::parse(slurp(dir_ / "c" / "fits" / "tibia_r.json"));
  EXPECT_NEAR(tibia.at("scale").get<double>(), 1.08, 0.01);
  EXPECT_NE(result.summary.find("tibia_r: s = 1.07"), std::string::npos) << result.summary;
}

// Study d: the same person's right tibia mirrored onto her left. After refinement the
// symmetric mean surface distance is under a millimetre (0.836 mm seen), and
// the tibial tuberosity, 29 mm from where the surfaces put it, is the one landmark marked
// inconsistent.
TEST_F(Pipeline, StudyDMirrorsTheVhfRightTibiaOntoTheLeftWithinAMillimetre) {
  RunOptions options;
  options.output = dir_ / "d";
  options.render = false;
  const RunResult result = runStudy(readStudy(kStudies / "d-vhf-right-to-vhf-left.toml"), options);
  const nlohmann::json fit = nlohmann::json::parse(slurp(dir_ / "d" / "fits" / "tibia_r.json"));
  EXPECT_LT(fit.at("determinant").get<double>(), 0.0);
  EXPECT_LT(fit.at("surface").at("after").at("mean").get<double>(), 1.0);
  EXPECT_GT(fit.at("surface").at("before").at("mean").get<double>(), 2.0);  // the landmarks alone: 2.4 mm
  for (const auto& landmark : fit.at("landmarks")) {
    EXPECT_EQ(landmark.at("inconsistent").get<bool>(), landmark.at("name") == "tibial_tuberosity") << landmark;
  }
  // The atlas's 42 tibial points, mapped and relabelled to the left side.
  const std::string table = slurp(dir_ / "d" / "atlas" / "scaled.csv");
  EXPECT_NE(table.find("\ntib_ant_l,"), std::string::npos);
  EXPECT_NE(result.summary.find("42 points mapped"), std::string::npos) << result.summary;
  // The mirror the sides ask for is a note, not a warning.
  EXPECT_FALSE(hasWarning(result.warnings, WarningCode::FitMirrorUnasked));
  EXPECT_FALSE(hasWarning(result.warnings, WarningCode::FitSidesDisagree));
  EXPECT_TRUE(std::any_of(result.notes.begin(), result.notes.end(),
                          [](const std::string& n) { return n.find("tibia_r: the fit is a mirror") != std::string::npos; }));
}

// One cause, one warning. Study c's right tibia forced to mirror onto a right tibia: the
// sides forbid it, fit.sides_disagree (high) alone. Study d's mirror with no subject side
// stated: fit.mirror_unasked (medium) alone.
TEST_F(Pipeline, AMirrorTheSidesDoNotAskForIsOneWarning) {
  RunOptions options;
  options.render = false;
  options.output = dir_ / "same-sides";
  const RunResult same = runStudy(
      readStudy(variant("c-known-truth.toml", "[fit.tibia_r]\nreflection = \"allow\"", "[fit.tibia_r]\nreflection = \"force\"")),
      options);
  EXPECT_TRUE(hasWarning(same.warnings, WarningCode::FitSidesDisagree));
  EXPECT_FALSE(hasWarning(same.warnings, WarningCode::FitMirrorUnasked));
  const auto disagree = std::find_if(same.warnings.begin(), same.warnings.end(),
                                     [](const Warning& w) { return w.code == "fit.sides_disagree"; });
  ASSERT_NE(disagree, same.warnings.end());
  EXPECT_NE(disagree->message.find("tibia_r: the fit mirrors (det R = -1; forced) although the subject's bone is right"),
            std::string::npos)
      << disagree->message;
  options.output = dir_ / "no-side";
  const RunResult unstated = runStudy(readStudy(variant("d-vhf-right-to-vhf-left.toml", "\nside = \"left\"", "")), options);
  EXPECT_TRUE(hasWarning(unstated.warnings, WarningCode::FitMirrorUnasked));
  EXPECT_FALSE(hasWarning(unstated.warnings, WarningCode::FitSidesDisagree));
}

// Study f: study d from the left tibia's mesh alone, its landmarks transferred from the
// right tibia's. The transfer is recorded (a note, fits/*.transfer.json, the landmarks it
// placed, run.json), no rule-picked tuberosity is left to flag, and the 42 attachments land
// within 2 mm of study d's (0.57 mm median seen).
TEST_F(Pipeline, StudyFRunsFromTheSubjectsMeshAloneAndAgreesWithStudyD) {
  RunOptions options;
  options.render = false;
  options.output = dir_ / "d";
  runStudy(readStudy(kStudies / "d-vhf-right-to-vhf-left.toml"), options);
  options.output = dir_ / "f";
  const RunResult result = runStudy(readStudy(kStudies / "f-vhf-right-to-vhf-left-meshes-only.toml"), options);
  EXPECT_NE(result.summary.find("landmarks were transferred from the specimen's by the meshes alone"), std::string::npos)
      << result.summary;
  const nlohmann::json transfer = nlohmann::json::parse(slurp(dir_ / "f" / "fits" / "tibia_r.transfer.json"));
  EXPECT_TRUE(transfer.at("mirrored").get<bool>());
  EXPECT_EQ(transfer.at("landmarks").size(), 8u);
  EXPECT_TRUE(std::filesystem::exists(dir_ / "f" / "fits" / "tibia_r.subject-landmarks.csv"));
  const nlohmann::json record = nlohmann::json::parse(slurp(dir_ / "f" / "run.json"));
  EXPECT_EQ(record.at("bones").at("tibia_r").at("subject_landmarks"), "transferred");
  const nlohmann::json cv = nlohmann::json::parse(slurp(dir_ / "f" / "crossval" / "tibia_r.json"));
  EXPECT_EQ(cv.at("summary").at("flagged_folds").get<int>(), 0);
  const auto points = [&](const char* study) {
    std::map<std::pair<std::string, std::string>, Eigen::Vector3d> out;
    const nlohmann::json scaled = nlohmann::json::parse(slurp(dir_ / study / "atlas" / "scaled.json"));
    for (const nlohmann::json& p : scaled.at("points")) {
      if (!p.at("mapped").get<bool>()) continue;
      out[{p.at("muscle"), p.at("role")}] = Eigen::Vector3d(p.at("subject")[0], p.at("subject")[1], p.at("subject")[2]);
    }
    return out;
  };
  const auto d = points("d"), f = points("f");
  ASSERT_EQ(f.size(), 42u);
  for (const auto& [key, position] : f) {
    ASSERT_EQ(d.count(key), 1u) << key.first;
    EXPECT_LT((position - d.at(key)).norm(), 2.0) << key.first << " " << key.second;
  }
}

TEST(StudyFile, TransferIsForTheSubjectAndNeedsBothMeshes) {
  const fs::path dir = fs::temp_directory_path() / ("osteoscale-transfer-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string specimens = std::string(OSTEOSCALE_SPECIMENS);
  const auto write = [&](const std::string& name, const std::string& specimen, const std::string& subject) {
    const std::filesystem::path path = dir / name;
    std::ofstream(path) << "name = \"t\"\noutput = \"out\"\n[atlas]\ntable = \"" << specimens << "/vhf-right/tibia_r_attachments.csv\"\n"
                        << "[specimen.tibia_r]\n" << specimen << "\n[subject.tibia_r]\n" << subject << "\n";
    return path;
  };
  const std::string right = "mesh = \"" + specimens + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl\"\n";
  EXPECT_THROW_WITH(readStudy(write("a.toml", right + "landmarks = \"transfer\"", right + "landmarks = \"transfer\"")),
                    ParseError, "\"transfer\" is for the subject");
  EXPECT_THROW_WITH(readStudy(write("b.toml", right + "landmarks = \"" + specimens + "/vhf-right/tibia_r.landmarks.csv\"",
                                    "landmarks = \"transfer\"")),
                    ParseError, "both sides need a mesh");
  fs::remove_all(dir);
}

// Study d's atlas is derived: gait2392's tibial attachments as study b maps them onto the
// VHF right tibia (specimens/vhf-right/PROVENANCE.md gives the commands). If study b's
// fit changes, the bundled table is stale; this says so, to the table's 9 digits.
TEST_F(Pipeline, StudyDsAtlasIsWhatStudyBMapsOntoTheRightTibia) {
  RunOptions options;
  options.output = dir_ / "b";
  options.render = false;
  runStudy(readStudy(kStudies / "b-gait2392-right-to-vhf-right.toml"), options);
  const AtlasTable from_b = readAtlasCsv(dir_ / "b" / "atlas" / "scaled.csv");
  const AtlasTable bundled = readAtlasCsv(fs::path(OSTEOSCALE_SPECIMENS) / "vhf-right" / "tibia_r_attachments.csv");
  std::map<std::string, Eigen::Vector3d> expected;
  for (const AtlasMuscle& muscle : from_b.muscles) {
    for (const AtlasPoint& point : muscle.points) {
      if (point.body == "tibia_r") expected[muscle.name + " " + point.role] = point.position;
    }
  }
  std::size_t compared = 0;
  for (const AtlasMuscle& muscle : bundled.muscles) {
    for (const AtlasPoint& point : muscle.points) {
      if (point.body != "tibia_r") {
        EXPECT_TRUE(point.omitted) << muscle.name << " " << point.role;  // only the tibia was fitted
        continue;
      }
      const auto found = expected.find(muscle.name + " " + point.role);
      ASSERT_NE(found, expected.end()) << muscle.name << " " << point.role;
      EXPECT_LT((point.position - found->second).norm(), 1e-5)
          << muscle.name << " " << point.role << ": regenerate specimens/vhf-right/tibia_r_attachments.csv as its "
          << "PROVENANCE.md says";
      ++compared;
    }
  }
  EXPECT_EQ(compared, expected.size());
  EXPECT_EQ(compared, 42u);
}

/// Study e's truth (specimens/known-truth-bent/truth.json): y = L x + t, then the bend.
Eigen::Vector3d bentTruth(const nlohmann::json& truth, const Eigen::Vector3d& p) {
  Eigen::Vector3d q;
  for (int r = 0; r < 3; ++r) {
    q(r) = truth["translation"][r].get<double>();
    for (int c = 0; c < 3; ++c) q(r) += truth["linear"][r][c].get<double>() * p(c);
  }
  const double t = (p.y() - truth["bend_centre_y"].get<double>()) / truth["bend_half_length"].get<double>();
  q.x() += truth["bend_x"].get<double>() * t * t;
  q.z() += truth["bend_z"].get<double>() * t * t * t;
  return q;
}

/// The median over the mapped points of @p scaled of |mapped - truth|, and of the same
/// through the fit's similarity (`scale`, `rotation`, `translation` of @p fit).
std::pair<double, double> medianErrors(const nlohmann::json& scaled, const nlohmann::json& fit,
                                       const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& truth) {
  const SimilarityTransform similarity = transformFromFitJson(fit, "fit");
  std::vector<double> model, plain;
  for (const auto& point : scaled.at("points")) {
    if (!point.at("mapped").get<bool>()) continue;
    const Eigen::Vector3d specimen(point["specimen"][0], point["specimen"][1], point["specimen"][2]);
    const Eigen::Vector3d subject(point["subject"][0], point["subject"][1], point["subject"][2]);
    model.push_back((subject - truth(specimen)).norm());
    plain.push_back((similarity.apply(specimen) - truth(specimen)).norm());
  }
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  return {median(model), median(plain)};
}

// Study e: a truth no similarity can follow. The issue's goals: auto does not pick the
// similarity, and the chosen model's attachments lie a median at most half as far from
// the truth as the similarity's (seen: tps, 0.75 mm against 6.17 mm).
TEST_F(Pipeline, StudyEsBentTruthIsMappedByASplineAtLessThanHalfTheSimilaritysError) {
  RunOptions options;
  options.output = dir_ / "e";
  options.render = false;
  runStudy(readStudy(kStudies / "e-known-truth-bent.toml"), options);
  const nlohmann::json fit = nlohmann::json::parse(slurp(dir_ / "e" / "fits" / "tibia_r.json"));
  EXPECT_NE(fit.at("model"), "similarity") << fit.at("model_rule");
  const nlohmann::json truth =
      nlohmann::json::parse(slurp(fs::path(OSTEOSCALE_SPECIMENS) / "known-truth-bent" / "truth.json"));
  const auto [model, similarity] =
      medianErrors(nlohmann::json::parse(slurp(dir_ / "e" / "atlas" / "scaled.json")), fit,
                   [&](const Eigen::Vector3d& p) { return bentTruth(truth, p); });
  EXPECT_LT(model, 0.5 * similarity) << model << " mm against " << similarity << " mm";
  EXPECT_GT(similarity, 3.0);  // the truth is far from any similarity: this test can fail
  // Every model's folds are written beside the chosen one's.
  for (const char* name : {"similarity", "affine", "tps"}) {
    EXPECT_TRUE(fs::exists(dir_ / "e" / "crossval" / (std::string("tibia_r.") + name + ".json"))) << name;
  }
  EXPECT_NE(slurp(dir_ / "e" / "report.md").find("| **tps** | 1."), std::string::npos);  // the model table, the choice emphasised
}

// Study c with model = "auto": a similarity truth. auto must keep the similarity, or
// lose no more than 10 % against it at the attachments.
TEST_F(Pipeline, AutoOnStudyCsSimilarityTruthLosesAtMostTenPercent) {
  const fs::path study = variant("c-known-truth.toml", "[fit.tibia_r]\nreflection = \"allow\"",
                                 "[fit.tibia_r]\nreflection = \"allow\"\nmodel = \"auto\"");
  RunOptions options;
  options.output = dir_ / "c";
  options.render = false;
  runStudy(readStudy(study), options);
  const nlohmann::json fit = nlohmann::json::parse(slurp(dir_ / "c" / "fits" / "tibia_r.json"));
  ASSERT_TRUE(fit.contains("models"));
  const auto truth = knownTruth();
  const nlohmann::json scaled = nlohmann::json::parse(slurp(dir_ / "c" / "atlas" / "scaled.json"));
  nlohmann::json tibia_only = {{"points", nlohmann::json::array()}};
  for (const auto& point : scaled.at("points")) {
    if (point.at("specimen_body") == "tibia_r") tibia_only["points"].push_back(point);
  }
  const auto [model, similarity] = medianErrors(tibia_only, fit, truth);
  EXPECT_LE(model, 1.1 * similarity) << fit.at("model") << ": " << model << " mm against " << similarity << " mm";
}

TEST(StudyFile, ASideThatContradictsItsDerivationsFrameIsRefused) {
  // The VHF left tibia's derivation has a left bone's frame; calling that bone right used
  // to pass unnoticed.
  const std::string specimens = OSTEOSCALE_SPECIMENS;
  const std::string path = ::testing::TempDir() + "/side_study.toml";
  std::ofstream(path) << fmt::format(
      "name = \"x\"\noutput = \"out\"\n[atlas]\ntable = \"{0}/vhf-right/tibia_r_attachments.csv\"\n"
      "[specimen.tibia_r]\nderivation = \"{0}/vhf-right/tibia_r.derive.toml\"\nside = \"right\"\n"
      "[subject.tibia_r]\nderivation = \"{0}/vhf-left/tibia_l.derive.toml\"\nside = \"right\"\n",
      specimens);
  EXPECT_THROW_WITH(readStudy(path), ParseError,
                    "'subject.tibia_r.side' is right, but the frame of its derivation '" + specimens +
                        "/vhf-left/tibia_l.derive.toml' is a left bone's");
}

TEST(StudyBone, TitlesNameTheSubjectsSideAndTheAtlasBody) {
  StudyBone bone;
  bone.body = "tibia_r";
  bone.subject.side = "left";
  EXPECT_EQ(boneTitle(bone, true), "subject left tibia; atlas tibia_r, mirrored");
  bone.body = "Femur-Right";
  bone.subject.side = "";
  EXPECT_EQ(boneTitle(bone, false), "subject Femur; atlas Femur-Right");
  bone.body = "r";
  EXPECT_EQ(boneTitle(bone, false), "subject r; atlas r");  // nothing left but a side: the name itself
}

TEST_F(Pipeline, WritesTheReportWithTheSameNumbersAsTheJson) {
  RunOptions options;
  options.output = dir_ / "a";
  options.image_size = {640, 360};
  const RunResult result = runStudy(readStudy(kStudies / "a-gait2392-right-to-vhf-left.toml"), options);
  for (const char* file : {"report.html", "report.md", "summary.txt", "fits/tibia_r.json", "fits/tibia_r.txt",
                           "crossval/tibia_r.csv", "crossval/tibia_r.json", "crossval/tibia_r.md", "atlas/scaled.csv",
                           "atlas/scaled.json", "images/tibia_r_overlay.png", "images/tibia_r_attachments.png",
                           "images/tibia_r_crossval.png", "exports/tibia_r_specimen_mapped.stl",
                           "exports/tibia_r_specimen_mapped.vtp", "exports/tibia_r_attachments.mrk.json",
                           "exports/tibia_r_attachments.vtp", "exports/tibia_r_subject_landmarks.mrk.json",
                           "exports/tibia_r_specimen_landmarks_mapped.mrk.json", "model/scaled.osim"}) {
    EXPECT_TRUE(fs::exists(dir_ / "a" / file)) << file;
  }
  const nlohmann::json fit = nlohmann::json::parse(slurp(dir_ / "a" / "fits" / "tibia_r.json"));
  const nlohmann::json cv = nlohmann::json::parse(slurp(dir_ / "a" / "crossval" / "tibia_r.json"));
  const std::string html = slurp(dir_ / "a" / "report.html");
  const std::string md = slurp(dir_ / "a" / "report.md");
  const std::string scale = fmt::format("{:.4f}", fit.at("scale").get<double>());
  const std::string rms = fmt::format("{:.2f}", fit.at("rms").get<double>());
  const std::string median = fmt::format("{:.2f}", cv.at("summary").at("median").at("distance").get<double>());
  for (const std::string& number : {scale, rms, median}) {
    EXPECT_NE(html.find("<td>" + number + "</td>"), std::string::npos) << number;
    EXPECT_NE(md.find(" " + number + " |"), std::string::npos) << number;
  }
  EXPECT_NE(html.find("data:image/png;base64,iVBORw0KGgo"), std::string::npos);  // embedded, self-contained
  EXPECT_EQ(html.find("src=\"images/"), std::string::npos);
  EXPECT_NE(md.find("](images/tibia_r_overlay.png)"), std::string::npos);
  EXPECT_NE(md.find("the fit is a mirror"), std::string::npos);  // the warning is in the report
  EXPECT_NE(result.summary.find("det R = -1 (mirror)"), std::string::npos);
  // The mirror relabels: the subject's muscles are left-side ones.
  EXPECT_NE(slurp(dir_ / "a" / "atlas" / "scaled.csv").find("\nsoleus_l,"), std::string::npos);
}

TEST_F(Pipeline, TheReportsThreeDViewShowsTheNumbersOfTheAtlasAndTheFit) {
  // The view's scene (docs/report-viewer.md) against the run's own JSON: every mapped
  // attachment of the bone at its scaled position with its predicted error, and every
  // landmark with its fit residual (study a's tibia keeps the similarity).
  RunOptions options;
  options.output = dir_ / "a";
  options.image_size = {640, 360};
  runStudy(readStudy(kStudies / "a-gait2392-right-to-vhf-left.toml"), options);
  const std::string html = slurp(dir_ / "a" / "report.html");
  const std::string open = "<script type=\"application/json\">";
  const std::size_t begin = html.find(open);
  ASSERT_NE(begin, std::string::npos);
  EXPECT_EQ(html.find(open, begin + 1), std::string::npos);  // one bone, one view
  const std::size_t end = html.find("</script>", begin);
  const nlohmann::json scene = nlohmann::json::parse(html.substr(begin + open.size(), end - begin - open.size()));
  EXPECT_EQ(scene.at("glb").get<std::string>().substr(0, 6), "Z2xURg");  // base64 of the glTF magic
  const nlohmann::json atlas = nlohmann::json::parse(slurp(dir_ / "a" / "atlas" / "scaled.json"));
  std::size_t on_bone = 0;
  for (const nlohmann::json& p : atlas.at("points")) {
    if (!p.at("mapped").get<bool>() || p.at("specimen_body") != "tibia_r") continue;
    const nlohmann::json& shown = scene.at("attachments").at(on_bone++);
    EXPECT_EQ(shown.at("muscle"), p.at("muscle"));
    EXPECT_EQ(shown.at("role"), p.at("role"));
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(shown.at("position").at(k), p.at("subject").at(k));
    EXPECT_DOUBLE_EQ(shown.at("predicted_error_mm").get<double>(), p.at("predicted_error").get<double>());
  }
  EXPECT_GT(on_bone, 10u);
  EXPECT_EQ(scene.at("attachments").size(), on_bone);
  const nlohmann::json fit = nlohmann::json::parse(slurp(dir_ / "a" / "fits" / "tibia_r.json"));
  ASSERT_EQ(fit.at("model"), "similarity");
  std::size_t landmarks = 0;
  for (const nlohmann::json& l : fit.at("landmarks")) {
    if (l.at("weight").get<double>() <= 0.0) continue;
    const nlohmann::json& shown = scene.at("landmarks").at(landmarks++);
    EXPECT_EQ(shown.at("name"), l.at("name"));
    EXPECT_NEAR(shown.at("residual_mm").get<double>(), l.at("distance").get<double>(), 1e-9);
  }
  EXPECT_EQ(scene.at("landmarks").size(), landmarks);
  EXPECT_NE(html.find("data-viewer=\"loading\""), std::string::npos);
  EXPECT_EQ(html.find("</script>", end + 1), html.rfind("</script>"));  // the viewer script, once
}

TEST_F(Pipeline, AnOpenSimAtlasGivesAScaledModelThatAgreesWithTheScaledTable) {
  RunOptions options;
  options.output = dir_ / "a";
  options.render = false;
  const RunResult result = runStudy(readStudy(kStudies / "a-gait2392-right-to-vhf-left.toml"), options);
  EXPECT_TRUE(result.wrote_model);
  const fs::path model = dir_ / "a" / "model" / "scaled.osim";
  ASSERT_TRUE(fs::exists(model));
  const OsimModel scaled = readOsimModel(model);
  const OsimModel input = readOsimModel(fs::path(OSTEOSCALE_SPECIMENS) / "gait2392-right/gait2392_millard2012muscle.osim");
  // The mirror (right atlas, left subject): the tibia_l muscles hold the mapped points, in
  // the frame the fit gives tibia_l on the subject (model/changes.json).
  const nlohmann::json changes = nlohmann::json::parse(slurp(dir_ / "a" / "model" / "changes.json"));
  ASSERT_EQ(changes.at("frames").size(), 1u);
  const nlohmann::json& frame_json = changes.at("frames")[0];
  EXPECT_EQ(frame_json.at("body"), "tibia_l");
  Eigen::Matrix3d axes;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) axes(r, c) = frame_json.at("axes")[r][c];
  }
  const Eigen::Vector3d origin(frame_json.at("origin")[0], frame_json.at("origin")[1], frame_json.at("origin")[2]);
  EXPECT_NEAR(axes.determinant(), 1.0, 1e-12);
  const TriangleMesh subject_bone = readMesh(dir_ / "a" / "model" / "tibia_l_subject.vtp");
  const nlohmann::json table = nlohmann::json::parse(slurp(dir_ / "a" / "atlas" / "scaled.json"));
  std::size_t compared = 0;
  std::vector<double> off_bone;
  for (const auto& point : table.at("points")) {
    if (!point.at("mapped").get<bool>()) continue;
    const std::string name = point.at("muscle");
    const auto found = std::find_if(scaled.muscles.begin(), scaled.muscles.end(),
                                    [&](const OsimMuscle& m) { return m.name == name; });
    ASSERT_NE(found, scaled.muscles.end()) << name;
    const std::string role = point.at("role");
    const std::size_t i = role == "origin" ? 0 : role == "insertion" ? found->points.size() - 1 : std::stoul(role.substr(3));
    EXPECT_EQ(found->points[i].body, "tibia_l") << name;
    EXPECT_EQ(point.at("body"), "tibia_l") << name;
    const Eigen::Vector3d subject(point.at("subject")[0], point.at("subject")[1], point.at("subject")[2]);
    const Eigen::Vector3d in_body = axes.transpose() * (subject - origin);  // mm
    // gait2392's left side is its right reflected (z -> -z), to the 1e-6 m its file holds.
    EXPECT_LT((1000.0 * found->points[i].location - in_body).norm(), 1e-3) << name << " " << role;
    off_bone.push_back(closestSurfacePoint(subject_bone, 1000.0 * found->points[i].location).distance);
    ++compared;
  }
  // In OpenSim the attachments lie on the subject's own bone, as near as in the scanner,
  // where the run's own check finds a median of 1.9-9.8 mm on the bundled studies (the
  // quadriceps insertions float above the plateau); in the scanner's frame they would
  // lie 0.8 m away.
  std::sort(off_bone.begin(), off_bone.end());
  EXPECT_LT(off_bone[off_bone.size() / 2], 10.0);
  EXPECT_EQ(compared, 42u);  // the 21 muscles' points on the tibia, via points included
  // refine = "surface": the fit JSON says how far the surfaces came, and never worse.
  const nlohmann::json fit = nlohmann::json::parse(slurp(dir_ / "a" / "fits" / "tibia_r.json"));
  EXPECT_LT(fit.at("surface").at("after").at("mean").get<double>(),
            fit.at("surface").at("before").at("mean").get<double>());
  EXPECT_EQ(nlohmann::json::parse(slurp(dir_ / "a" / "run.json")).at("bones").at("tibia_r").at("refine"), "surface");
  // The Slicer export holds the same points, each with its predicted error; it reads back.
  const fs::path exports = dir_ / "a" / "exports";
  const LandmarkSet markups = readLandmarks(exports / "tibia_r_attachments.mrk.json");
  ASSERT_EQ(markups.landmarks.size(), 42u);
  for (const auto& point : table.at("points")) {
    if (!point.at("mapped").get<bool>()) continue;
    const Landmark* exported = markups.find(point.at("muscle").get<std::string>() + "." + point.at("role").get<std::string>());
    ASSERT_NE(exported, nullptr);
    const Eigen::Vector3d subject(point.at("subject")[0], point.at("subject")[1], point.at("subject")[2]);
    EXPECT_LT((exported->position - subject).norm(), 1e-9);
  }
  const nlohmann::json slicer = nlohmann::json::parse(slurp(exports / "tibia_r_attachments.mrk.json"));
  EXPECT_NE(slicer.at("markups")[0].at("controlPoints")[0].at("description").get<std::string>().find("predicted error"),
            std::string::npos);
  const std::string landmarks = slurp(exports / "tibia_r_subject_landmarks.mrk.json");
  EXPECT_NE(landmarks.find("leave-one-out distance"), std::string::npos);
  const std::string vtp = slurp(exports / "tibia_r_attachments.vtp");
  EXPECT_NE(vtp.find("NumberOfPoints=\"42\""), std::string::npos);
  EXPECT_NE(vtp.find("Name=\"predicted_error_mm\""), std::string::npos);
  EXPECT_NE(vtp.find("Name=\"muscle\""), std::string::npos);
  EXPECT_EQ(readMesh(exports / "tibia_r_specimen_mapped.vtp").faceCount(),
            readMesh(exports / "tibia_r_specimen_mapped.stl").faceCount());
  // The right side stays the generic model's; the counterpart body shows the subject's
  // bone first, then the mapped meshes.
  EXPECT_EQ(scaled.muscles.front().points.front().location, input.muscles.front().points.front().location);
  const OsimBody* left = scaled.body("tibia_l");
  ASSERT_NE(left, nullptr);
  ASSERT_EQ(left->geometry.size(), 3u);
  for (const OsimGeometry& g : left->geometry) EXPECT_TRUE(fs::exists(model.parent_path() / g.file)) << g.file;
  EXPECT_EQ(left->geometry[0].file, "tibia_l_subject.vtp");
  EXPECT_EQ(left->geometry[2].file, "fibula_mapped.vtp");
  // The mirror, asked for by the sides, is a note; so is the model's counterpart body.
  EXPECT_NE(std::find_if(result.notes.begin(), result.notes.end(),
                         [](const std::string& w) { return w.find("model: body 'tibia_r' is mirrored") == 0; }),
            result.notes.end());
  EXPECT_NE(std::find_if(result.notes.begin(), result.notes.end(),
                         [](const std::string& w) { return w.find("tibia_r: the fit is a mirror") == 0; }),
            result.notes.end());
  EXPECT_EQ(std::find_if(result.warnings.begin(), result.warnings.end(),
                         [](const Warning& w) { return w.message.find("mirror") != std::string::npos; }),
            result.warnings.end());
  const std::string html = slurp(dir_ / "a" / "report.html");
  EXPECT_NE(html.find("<details class=\"notes\"><summary>Notes ("), std::string::npos);
  // The refinement's result is in the report's first table, not only in fits/*.txt.
  EXPECT_NE(html.find(fmt::format("{:.2f} → {:.2f} refined", fit.at("surface").at("before").at("mean").get<double>(),
                                  fit.at("surface").at("after").at("mean").get<double>())),
            std::string::npos);
}

TEST_F(Pipeline, ABodyMayHaveSeveralMeshes) {
  // The fibula given beside the tibia: drawn and measured with it as one surface.
  const fs::path csv_study = variant("c-known-truth.toml", "mesh = \"../known-truth/tibia_r.stl\"",
                                     "mesh = [\"../known-truth/tibia_r.stl\", \"../gait2392-right/fibula.vtp\"]");
  const Study study = readStudy(csv_study);
  ASSERT_FALSE(study.bones.empty());
  const auto bone = std::find_if(study.bones.begin(), study.bones.end(),
                                 [](const StudyBone& b) { return !b.subject.extra_meshes.empty(); });
  ASSERT_NE(bone, study.bones.end());
  EXPECT_EQ(bone->subject.extra_meshes.front().filename(), "fibula.vtp");
  const std::vector<fs::path> inputs = studyInputs(study);
  EXPECT_NE(std::find(inputs.begin(), inputs.end(), bone->subject.extra_meshes.front()), inputs.end());
  // It runs, and the subject tibia is drawn and measured with its fibula.
  RunOptions options;
  options.output = dir_ / "c";
  options.render = false;
  EXPECT_NO_THROW(runStudy(study, options));
}

TEST_F(Pipeline, AFailedRunLeavesNoFolderAndEarlierResultsIntact) {
  const fs::path earlier = dir_ / "out";
  const fs::path broken = variant("c-known-truth.toml", "../known-truth/tibia_r.landmarks.csv",
                                  "../known-truth/does-not-exist.csv");
  RunOptions options;
  options.output = earlier;
  options.render = false;
  runStudy(readStudy(kStudies / "c-known-truth.toml"), options);  // an earlier result of osteoscale's
  std::ofstream(earlier / "keep.txt") << "earlier";
  EXPECT_THROW_WITH(runStudy(readStudy(broken), options), IoError, "does-not-exist.csv");
  EXPECT_EQ(slurp(earlier / "keep.txt"), "earlier");
  std::size_t entries = 0;
  for (const auto& entry : fs::directory_iterator(dir_)) {
    ++entries;
    EXPECT_EQ(entry.path().filename(), "out");  // no staging folder left behind
  }
  EXPECT_EQ(entries, 1u);
  // A successful run then replaces the folder whole.
  runStudy(readStudy(kStudies / "c-known-truth.toml"), options);
  EXPECT_FALSE(fs::exists(earlier / "keep.txt"));
  EXPECT_TRUE(fs::exists(earlier / "report.md"));
}

TEST_F(Pipeline, RefusesAnOutputFolderThatHoldsAnInput) {
  RunOptions options;
  options.output = fs::path(OSTEOSCALE_SPECIMENS);
  options.render = false;
  EXPECT_THROW_WITH(runStudy(readStudy(kStudies / "c-known-truth.toml"), options), InvalidArgumentError,
                    "holds the input");
}

TEST_F(Pipeline, DerivationAndRuleFilesAreInputsThatNoOutputMayReplace) {
  const Study study = readStudy(kStudies / "a-gait2392-right-to-vhf-left.toml");
  const fs::path derivation = study.bones.front().subject.derivation;
  const fs::path rules = study.bones.front().subject.rules;
  ASSERT_FALSE(derivation.empty());
  ASSERT_FALSE(rules.empty());
  const std::string before = slurp(derivation);
  EXPECT_THROW_WITH(renderStudyImage(study, "tibia_r", SummaryImage::Overlay, {64, 64}, derivation),
                    InvalidArgumentError, "is one of the inputs");
  EXPECT_THROW_WITH(renderStudyImage(study, "tibia_r", SummaryImage::Overlay, {64, 64}, rules), InvalidArgumentError,
                    "is one of the inputs");
  EXPECT_EQ(slurp(derivation), before);
  RunOptions options;
  options.output = rules.parent_path();
  options.render = false;
  EXPECT_THROW_WITH(runStudy(study, options), InvalidArgumentError, "holds the input");
}

TEST_F(Pipeline, UnknownLabelledMusclesAreAWarningNotSilence) {
  const fs::path study = variant("c-known-truth.toml", "[atlas]", "[images]\nlabel_muscles = [\"soleus_rr\"]\n[atlas]");
  RunOptions options;
  options.output = dir_ / "out";
  options.render = false;
  const RunResult result = runStudy(readStudy(study), options);
  const bool warned = std::any_of(result.warnings.begin(), result.warnings.end(), [](const Warning& w) {
    return w.code == "images.unknown_label" &&
           w.message.find("label_muscles names 'soleus_rr', which is no muscle of the atlas") != std::string::npos;
  });
  EXPECT_TRUE(warned);
  // run.json carries every warning with its code and severity, as the run gave them.
  const nlohmann::json record = nlohmann::json::parse(slurp(dir_ / "out" / "run.json"));
  ASSERT_EQ(record.at("warnings").size(), result.warnings.size());
  for (std::size_t i = 0; i < result.warnings.size(); ++i) {
    EXPECT_EQ(record["warnings"][i].at("code"), result.warnings[i].code);
    EXPECT_EQ(record["warnings"][i].at("severity"), std::string(severityName(result.warnings[i].severity)));
    EXPECT_EQ(record["warnings"][i].at("message"), result.warnings[i].message);
  }
  EXPECT_EQ(record.at("notes").size(), result.notes.size());
  // The label draws nothing, and changes no result: the report keeps it with the notes.
  const std::string md = slurp(dir_ / "out" / "report.md");
  const std::size_t notes = md.find("\n## Notes (");
  ASSERT_NE(notes, std::string::npos) << md;
  EXPECT_GT(md.find("- **low** `images.unknown_label`: images: label_muscles names 'soleus_rr'"), notes) << md;
}

TEST(StudyReportWarnings, JsonRoundTripsThemAndReadsAnOlderDocumentsSentencesAsUnclassified) {
  const std::vector<Warning> given{{WarningCode::FitScaleImplausible, "the scale s = 915"},
                                   {WarningCode::MeshZeroAreaFaces, "mesh 'a.stl' has 2 zero-area face(s)"}};
  EXPECT_EQ(warningsFromJson(warningsToJson(given), "fit.json"), given);
  const std::vector<Warning> older = warningsFromJson(nlohmann::json::array({"handedness is weakly determined"}), "fit.json");
  ASSERT_EQ(older.size(), 1u);
  EXPECT_EQ(older[0].code, "unclassified");
  EXPECT_EQ(older[0].severity, Severity::Medium);
  EXPECT_EQ(older[0].message, "handedness is weakly determined");
  EXPECT_THROW_WITH(warningsFromJson(nlohmann::json::array({{{"code", "fit.scale_implausible"}}}), "old/fit.json"),
                    ParseError, "old/fit.json");
  EXPECT_THROW_WITH(
      warningsFromJson(nlohmann::json::array({{{"code", "x"}, {"severity", "severe"}, {"message", "m"}}}), "fit.json"),
      ParseError, "expected high, medium or low");
}

TEST(StudyReportWarnings, TheOnesToActOnComeFirstAndThoseThatChangeNoResultGoWithTheNotes) {
  StudyReport report;
  report.name = "order";
  report.warnings = {{WarningCode::MeshDuplicateFaces, "tibia_r: mesh 'geometry/tibia.vtp' has 3 duplicate face(s)"},
                     {WarningCode::FitHandednessWeak, "tibia_r: handedness is weakly determined"},
                     {WarningCode::FitScaleImplausible, "femur_r: the scale s = 915"}};
  report.notes = {"tibia_r: the fit is a mirror"};
  const std::string md = formatStudyMarkdown(report);
  const std::size_t high = md.find("- **high** `fit.scale_implausible`: femur_r: the scale s = 915");
  const std::size_t medium = md.find("- **medium** `fit.handedness_weak`: tibia_r: handedness");
  const std::size_t notes = md.find("## Notes (2)");
  const std::size_t low = md.find("- **low** `mesh.duplicate_faces`: tibia_r: mesh");
  ASSERT_NE(high, std::string::npos) << md;
  ASSERT_NE(medium, std::string::npos) << md;
  ASSERT_NE(notes, std::string::npos) << md;
  ASSERT_NE(low, std::string::npos) << md;
  EXPECT_LT(high, medium);
  EXPECT_LT(medium, notes);
  EXPECT_LT(notes, low);
  const std::string html = formatStudyHtml(report, {});
  const std::size_t details = html.find("<details class=\"notes\"><summary>Notes (2): what was done as the study asks, "
                                        "and what changes no result</summary>");
  ASSERT_NE(details, std::string::npos) << html;
  EXPECT_LT(html.find("<li class=\"high\"><span class=\"severity\">high</span> <code>fit.scale_implausible</code>"),
            html.find("<li class=\"medium\">"));
  EXPECT_GT(html.find("<li class=\"low\"><span class=\"severity\">low</span> <code>mesh.duplicate_faces</code>"), details);
  // No warning to act on: the list says so.
  report.warnings.erase(report.warnings.begin() + 1, report.warnings.end());
  EXPECT_NE(formatStudyMarkdown(report).find("## Warnings\n\n- none\n"), std::string::npos) << formatStudyMarkdown(report);
}

// The trial that deleted a home folder: `run --output ~` must refuse, and touch nothing.
TEST_F(Pipeline, NeverReplacesAFolderItDidNotWrite) {
  const fs::path home = dir_ / "home";
  fs::create_directories(home / ".ssh");
  std::ofstream(home / ".ssh" / "id_ed25519") << "secret";
  RunOptions options;
  options.output = home;
  options.render = false;
  EXPECT_THROW_WITH(runStudy(readStudy(kStudies / "c-known-truth.toml"), options), InvalidArgumentError,
                    "is not empty and was not written by osteoscale");
  EXPECT_EQ(slurp(home / ".ssh" / "id_ed25519"), "secret");
  // A foreign run.json is not osteoscale's marker either.
  std::ofstream(home / "run.json") << R"({"tool": "something else"})";
  EXPECT_THROW(runStudy(readStudy(kStudies / "c-known-truth.toml"), options), InvalidArgumentError);
  EXPECT_EQ(slurp(home / ".ssh" / "id_ed25519"), "secret");
  // A file, and a link to a folder, are refused too.
  std::ofstream(dir_ / "file") << "x";
  options.output = dir_ / "file";
  EXPECT_THROW_WITH(runStudy(readStudy(kStudies / "c-known-truth.toml"), options), InvalidArgumentError,
                    "is not a folder");
  fs::create_directory_symlink(home, dir_ / "link");
  options.output = dir_ / "link";
  EXPECT_THROW_WITH(runStudy(readStudy(kStudies / "c-known-truth.toml"), options), InvalidArgumentError,
                    "is a symbolic link");
  EXPECT_EQ(slurp(home / ".ssh" / "id_ed25519"), "secret");
  options.output = fs::path("/");
  EXPECT_THROW_WITH(runStudy(readStudy(kStudies / "c-known-truth.toml"), options), InvalidArgumentError,
                    "names no folder of its own");
}

TEST_F(Pipeline, AResultWrittenBeforeRunJsonExistedMayBeReplacedButNothingMore) {
  RunOptions options;
  options.output = dir_ / "old";
  options.render = false;
  runStudy(readStudy(kStudies / "c-known-truth.toml"), options);
  // As version 0.1 wrote it: no run.json, no exports/, its meshes in meshes/.
  fs::remove(dir_ / "old" / "run.json");
  fs::rename(dir_ / "old" / "exports", dir_ / "old" / "meshes");
  EXPECT_NO_THROW(runStudy(readStudy(kStudies / "c-known-truth.toml"), options));
  fs::remove(dir_ / "old" / "run.json");
  fs::rename(dir_ / "old" / "exports", dir_ / "old" / "meshes");
  std::ofstream(dir_ / "old" / "thesis.tex") << "not osteoscale's";  // one file more: refused
  EXPECT_THROW_WITH(runStudy(readStudy(kStudies / "c-known-truth.toml"), options), InvalidArgumentError,
                    "was not written by osteoscale");
  EXPECT_EQ(slurp(dir_ / "old" / "thesis.tex"), "not osteoscale's");
}

TEST_F(Pipeline, AnEmptyFolderATrailingSlashAndAbandonedStagingAreHandled) {
  const fs::path out = dir_ / "out";
  fs::create_directories(out);
  // What a killed run leaves: a staging folder with its marker and a dead process id
  // (pid_max is at most 2^22 on Linux), and an old result it had swapped out.
  const fs::path abandoned = dir_ / ".out.tmp-4999999-0badf00d";
  fs::create_directories(abandoned / "fits");
  std::ofstream(abandoned / ".osteoscale-staging") << "4999999";
  const fs::path swapped = dir_ / ".out.tmp-4999998-0badf00d";
  fs::create_directories(swapped);
  std::ofstream(swapped / "run.json") << R"({"tool": "osteoscale"})";
  const fs::path foreign = dir_ / ".out.tmp-4999997-0badf00d";  // not osteoscale's: kept
  fs::create_directories(foreign);
  std::ofstream(foreign / "mine.txt") << "mine";
  // Killed between creating its staging folder and renaming its marker into place: empty,
  // or holding only the marker's temporary file.
  const fs::path unmarked = dir_ / ".out.tmp-4999996-0badf00d";
  fs::create_directories(unmarked);
  const fs::path half_marked = dir_ / ".out.tmp-4999995-0badf00d";
  fs::create_directories(half_marked);
  std::ofstream(half_marked / "..osteoscale-staging.tmp-4999995-12345678") << "49";
  RunOptions options;
  options.output = fs::path(out.string() + "/");
  options.render = false;
  const RunResult result = runStudy(readStudy(kStudies / "c-known-truth.toml"), options);
  EXPECT_EQ(result.output, out);
  EXPECT_TRUE(fs::exists(out / "run.json"));
  EXPECT_FALSE(fs::exists(abandoned));
  EXPECT_FALSE(fs::exists(swapped));
  EXPECT_FALSE(fs::exists(unmarked));
  EXPECT_FALSE(fs::exists(half_marked));
  EXPECT_EQ(slurp(foreign / "mine.txt"), "mine");
}

TEST(StudyFile, BoneNamesThatWouldEscapeTheOutputFolderAreRefused) {
  const fs::path dir = fs::temp_directory_path() / ("osteoscale-bonenames-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "a.csv") << "name,x,y,z\n";
  for (const std::string& body : {std::string("/abs/path/victim"), std::string("../../x"), std::string(".."),
                                  std::string("a\\u001b[31m"), std::string(300, 'b')}) {
    const std::string text = "name = \"t\"\noutput = \"out\"\n[atlas]\ntable = \"a.csv\"\n[specimen.\"" + body +
                             "\"]\nlandmarks = \"a.csv\"\n[subject.\"" + body + "\"]\nlandmarks = \"a.csv\"\n";
    try {
      parseStudy(text, dir / "s.toml");
      ADD_FAILURE() << "accepted bone '" << body << "'";
    } catch (const ParseError& e) {
      EXPECT_THAT(e.what(), ::testing::HasSubstr("it names output files, so it must be a plain name")) << body;
    }
  }
  fs::remove_all(dir);
}

TEST(StudyFile, ErrorsNameTheOffendingKeyAndLine) {
  const fs::path dir = fs::temp_directory_path() / ("osteoscale-studyfile-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "a.csv") << "name,x,y,z\n";
  const auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return dir / name;
  };
  const std::string base =
      "name = \"t\"\noutput = \"out\"\n[atlas]\ntable = \"a.csv\"\n[specimen.tibia_r]\nlandmarks = \"a.csv\"\n"
      "[subject.tibia_r]\nlandmarks = \"a.csv\"\n";
  EXPECT_NO_THROW(readStudy(write("ok.toml", base)));
  EXPECT_THROW_WITH(readStudy(write("typo.toml", base + "[fit.tibia_r]\nreflexion = \"allow\"\n")), ParseError,
                    "typo.toml:10: 'fit.tibia_r.reflexion': unknown key");
  EXPECT_THROW_WITH(readStudy(write("mode.toml", base + "[fit.tibia_r]\nreflection = \"sometimes\"\n")), ParseError,
                    "mode.toml:10: 'fit.tibia_r.reflection': unknown reflection mode 'sometimes'");
  EXPECT_THROW_WITH(readStudy(write("side.toml", base + "[subject.femur_r]\nlandmarks = \"a.csv\"\n")), ParseError,
                    "'specimen.femur_r': missing");
  EXPECT_THROW_WITH(readStudy(write("units.toml", base + "[fit.tibia_r]\n" "mode = 3\n")), ParseError,
                    "'fit.tibia_r.mode': must be a string");
  EXPECT_THROW_WITH(readStudy(write("refine.toml", base + "[fit.tibia_r]\nrefine = \"icp\"\n")), ParseError,
                    "'fit.tibia_r.refine': 'icp' is neither surface nor none");
  EXPECT_TRUE(readStudy(write("refine2.toml", base + "[fit.tibia_r]\nrefine = \"surface\"\n")).bones[0].refine_surface);
  EXPECT_EQ(readStudy(write("labels.toml", base + "[images]\nlabel_muscles = [\"soleus_r\"]\n")).label_muscles,
            std::vector<std::string>{"soleus_r"});
  EXPECT_THROW_WITH(readStudy(write("labels2.toml", base + "[images]\nlabel_muscles = [3]\n")), ParseError,
                    "'images.label_muscles[0]': must be a string");
  EXPECT_THROW_WITH(readStudy(write("noatlas.toml", "name = \"t\"\noutput = \"o\"\n")), ParseError, "'atlas': missing");
  const std::string with_model = base.substr(0, base.find("table")) + "model = \"m.osim\"\n" +
                                 base.substr(base.find("[specimen"));
  EXPECT_EQ(parseStudy(with_model, dir / "m.toml").atlas.filename(), "m.osim");
  EXPECT_FALSE(parseStudy(with_model, dir / "m.toml").atlas_units.has_value());  // metres, by the file's kind
  EXPECT_THROW_WITH(readStudy(write("both.toml", base.substr(0, base.find("[specimen")) + "model = \"m.osim\"\n" +
                                                     base.substr(base.find("[specimen")))),
                    ParseError, "give either table (an attachment CSV) or model (an OpenSim .osim), and only one");
  EXPECT_THROW_WITH(parseStudy(with_model.substr(0, with_model.find("[specimen")) + "units = \"mm\"\n" +
                                   with_model.substr(with_model.find("[specimen")),
                               dir / "m.toml"),
                    ParseError, "'atlas.units': OpenSim models are in metres");
  EXPECT_THROW_WITH(parseStudy(base.substr(0, base.find("table")) + "model = \"m.csv\"\n" +
                                   base.substr(base.find("[specimen")),
                               dir / "m.toml"),
                    ParseError, "'atlas.model': must name an OpenSim model (.osim)");
  EXPECT_THROW_WITH(readStudy(write("bad.toml", "name = \n")), ParseError, "bad.toml:1: not valid TOML");
  // JSON, with comments.
  EXPECT_NO_THROW(readStudy(write("ok.json",
                                  "// a study\n{\"name\": \"t\", \"output\": \"out\", \"atlas\": {\"table\": \"a.csv\"},\n"
                                  " \"specimen\": {\"tibia_r\": {\"landmarks\": \"a.csv\"}}, /* both sides */\n"
                                  " \"subject\": {\"tibia_r\": {\"landmarks\": \"a.csv\", \"units\": \"mm\"}}}\n")));
  EXPECT_THROW_WITH(readStudy(write("unit.json",
                                    "{\"name\": \"t\", \"output\": \"out\", \"atlas\": {\"table\": \"a.csv\", \"units\": "
                                    "\"inch\"}, \"specimen\": {}, \"subject\": {}}")),
                    ParseError, "'atlas.units': unknown length unit 'inch'");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace osteoscale
