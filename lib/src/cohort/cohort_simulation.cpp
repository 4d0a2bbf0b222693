// `osteoscale simulate cohort` (docs/batch.md): a cohort with a known truth, made from the
// bundled gait2392 right tibia and femur, for batch runs and their tests.

#include "osteoscale/cohort/batch.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/core/statistics.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/scaling/scaling.h"
#include "osteoscale/core/version.h"

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <iterator>
#include <random>

namespace osteoscale {

namespace fs = std::filesystem;

namespace {

const char* const kBones[] = {"tibia_r", "femur_r"};

/// The subject's map of a specimen point: a bow of the bone along its long axis (OpenSim's
/// y), by `bow` times its length at the middle, then the similarity.
struct TrueMap {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double bow = 0.0;            ///< of the bone's length, along +x at the middle of its y range
  double y_low = 0.0, y_high = 1.0;  ///< the bone's extent along y, mm

  Eigen::Vector3d apply(Eigen::Vector3d p) const {
    const double length = y_high - y_low;
    const double t = (p.y() - y_low) / length;  // 0 .. 1 along the bone
    p.x() += bow * length * 4.0 * t * (1.0 - t);
    return scale * (rotation * p) + translation;
  }
  nlohmann::json json() const {
    return {{"scale", scale},
            {"rotation", {{rotation(0, 0), rotation(0, 1), rotation(0, 2)},
                          {rotation(1, 0), rotation(1, 1), rotation(1, 2)},
                          {rotation(2, 0), rotation(2, 1), rotation(2, 2)}}},
            {"translation", {translation.x(), translation.y(), translation.z()}},
            {"bow", bow},
            {"bow_axis", "x, quadratic along y over [y_low, y_high] of the specimen bone, mm"},
            {"y_low", y_low},
            {"y_high", y_high}};
  }
};

}  // namespace

namespace {

/// The bundled gait2392 folder, with both bones' meshes and landmarks.
/// @throws InvalidArgumentError for a cohort of none, or noise or bow out of range;
///         IoError when a bundled bone is missing
fs::path checkedSpecimens(const CohortSimulation& options) {
  if (options.subjects == 0) throw InvalidArgumentError("a simulated cohort needs at least one subject");
  if (!(options.landmark_noise >= 0.0) || !(options.max_bow >= 0.0) || options.max_bow > 0.2) {
    throw InvalidArgumentError(fmt::format("landmark noise {} mm must be >= 0 and the bow {} within [0, 0.2]",
                                           options.landmark_noise, options.max_bow));
  }
  const fs::path gait = fs::absolute(options.specimens).lexically_normal() / "gait2392-right";
  for (const char* bone : kBones) {
    for (const fs::path& file : {gait / (std::string(bone) + ".vtp"), gait / (std::string(bone) + ".landmarks.csv")}) {
      if (!fs::is_regular_file(file)) {
        throw IoError(fmt::format("cannot find the bundled bone '{}': give the specimens folder with --specimens",
                                  file.string()));
      }
    }
  }
  return gait;
}

/// What every subject is made from: the atlas and the specimen bones, read once.
struct SpecimenBones {
  AtlasTable atlas;
  std::vector<TriangleMesh> meshes;
  std::vector<LandmarkSet> landmarks;
};

/// One subject's bone: the specimen's mesh and landmarks (with noise) through
/// @p bone_map, written into @p folder; @return its truth, attachments included. The
/// noise is drawn from the cohort's one @p gauss, whose draws come in pairs.
nlohmann::json simulateBone(const SpecimenBones& specimen, std::size_t b, const TrueMap& bone_map,
                            const CohortSimulation& options, const fs::path& folder, std::mt19937_64& rng,
                            std::normal_distribution<double>& gauss) {
  const char* bone = kBones[b];
  const TriangleMesh& mesh = specimen.meshes[b];
  TriangleMesh subject_mesh = mesh;
  for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) subject_mesh.vertices.col(v) = bone_map.apply(mesh.vertices.col(v));
  subject_mesh.origin = (folder / (std::string(bone) + ".stl")).string();
  writeMesh(folder / (std::string(bone) + ".stl"), subject_mesh);
  LandmarkSet landmarks = specimen.landmarks[b];
  for (Landmark& l : landmarks.landmarks) {
    const auto noise = randomDraws<3>(gauss, rng);
    l.position = bone_map.apply(l.position) + options.landmark_noise * Eigen::Vector3d(noise[0], noise[1], noise[2]);
    l.extra.clear();
  }
  writeLandmarksCsv(folder / (std::string(bone) + ".landmarks.csv"), landmarks);
  nlohmann::json attachments = nlohmann::json::array();
  for (const AtlasMuscle& muscle : specimen.atlas.muscles) {
    for (const AtlasPoint& p : muscle.points) {
      if (p.body != bone || p.omitted) continue;
      const Eigen::Vector3d at = bone_map.apply(p.position);
      attachments.push_back({{"muscle", muscle.name}, {"role", p.role}, {"subject", {at.x(), at.y(), at.z()}}});
    }
  }
  nlohmann::json truth = bone_map.json();
  truth["attachments"] = attachments;
  return truth;
}

/// The batch template over the manifest's columns.
std::string cohortTemplate(const CohortSimulation& options, const fs::path& gait) {
  return fmt::format(
      "# A simulated cohort (osteoscale simulate cohort --subjects {} --seed {}): gait2392's right\n"
      "# tibia and femur under a random similarity per subject, every other subject's bones bent,\n"
      "# {} mm of landmark noise. Run: osteoscale batch template.toml manifest.csv --output out\n"
      "name = \"Simulated subject {{subject}}\"\n\n"
      "[atlas]\ntable = \"{}\"\nunits = \"m\"\nkeep_unmapped = true\nonly_fitted = true\n\n"
      "[specimen.tibia_r]\nderivation = \"{}\"\nside = \"right\"\n\n"
      "[specimen.femur_r]\nderivation = \"{}\"\nside = \"right\"\n\n"
      "[subject.tibia_r]\nmesh = \"{{tibia_mesh}}\"\nlandmarks = \"{{tibia_landmarks}}\"\nunits = \"mm\"\nside = \"right\"\n\n"
      "[subject.femur_r]\nmesh = \"{{femur_mesh}}\"\nlandmarks = \"{{femur_landmarks}}\"\nunits = \"mm\"\nside = \"right\"\n",
      options.subjects, options.seed, options.landmark_noise, (gait / "muscle_attachments.csv").string(),
      (gait / "tibia_r.derive.toml").string(), (gait / "femur_r.derive.toml").string());
}

}  // namespace

void simulateCohort(const CohortSimulation& options) {
  const fs::path gait = checkedSpecimens(options);
  fs::create_directories(options.output / "subjects");
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  SpecimenBones specimen;
  specimen.atlas = readAtlasCsv(gait / "muscle_attachments.csv", LengthUnit::Metre);
  for (const char* bone : kBones) {
    specimen.meshes.push_back(readMesh(gait / (std::string(bone) + ".vtp")));
    specimen.landmarks.push_back(readLandmarks(gait / (std::string(bone) + ".landmarks.csv")));
  }
  std::string manifest = "subject,tibia_mesh,tibia_landmarks,femur_mesh,femur_landmarks,scale,bow\n";
  nlohmann::json truth_all = nlohmann::json::object();
  for (std::size_t s = 0; s < options.subjects; ++s) {
    const std::string subject = fmt::format("sim{:04}", s + 1);
    // Absolute: the template anchors relative paths at its own folder, not here.
    const fs::path folder = fs::absolute(options.output / "subjects" / subject).lexically_normal();
    fs::create_directories(folder);
    // One similarity per subject (both bones: one body), a bow per bone.
    TrueMap map;
    map.scale = 0.85 + 0.3 * unit(rng);
    const auto direction = randomDraws<3>(gauss, rng);
    const Eigen::Vector3d axis = Eigen::Vector3d(direction[0], direction[1], direction[2]).normalized();
    map.rotation = Eigen::AngleAxisd((unit(rng) - 0.5) * 1.0, axis).toRotationMatrix();  // up to +-29 degrees
    const auto place = randomDraws<3>(unit, rng);
    map.translation = Eigen::Vector3d(200.0 * (place[0] - 0.5), 200.0 * (place[1] - 0.5), 900.0 + 100.0 * place[2]);
    const double bow = s % 2 == 1 ? options.max_bow * unit(rng) : 0.0;  // every other subject bent
    nlohmann::json truth = {{"subject", subject}, {"seed", options.seed}, {"landmark_noise_mm", options.landmark_noise}};
    std::vector<std::string> row{subject};
    for (std::size_t b = 0; b < std::size(kBones); ++b) {
      TrueMap bone_map = map;
      bone_map.bow = bow;
      bone_map.y_low = specimen.meshes[b].vertices.row(1).minCoeff();
      bone_map.y_high = specimen.meshes[b].vertices.row(1).maxCoeff();
      truth["bones"][kBones[b]] = simulateBone(specimen, b, bone_map, options, folder, rng, gauss);
      row.push_back((folder / (std::string(kBones[b]) + ".stl")).string());
      row.push_back((folder / (std::string(kBones[b]) + ".landmarks.csv")).string());
    }
    writeFileAtomically(folder / "truth.json", truth.dump(2) + "\n");
    truth_all[subject] = truth;
    manifest += fmt::format("{},{},{},{},{},{:.6f},{:.6f}\n", row[0], row[1], row[2], row[3], row[4], map.scale, bow);
  }
  writeFilesAtomically({{options.output / "manifest.csv", manifest},
                        {options.output / "template.toml", cohortTemplate(options, gait)},
                        {options.output / "truth.json", truth_all.dump(1) + "\n"}});
}

}  // namespace osteoscale
