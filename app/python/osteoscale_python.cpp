// The Python module's native part (`osteoscale._osteoscale`): the library's calls on
// numpy arrays. It converts and calls, as the command line does; the Python layer
// (osteoscale/__init__.py) checks shapes and dtypes and turns the JSON into arrays.

#include "osteoscale/crossval/crossval.h"
#include "osteoscale/report/crossval_report.h"
#include "osteoscale/core/error.h"
#include "osteoscale/pipeline/fit_bone.h"
#include "osteoscale/registration/landmark_transfer.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/models/models.h"
#include "osteoscale/core/atomic_file.h"
#include "osteoscale/opensim/kinematics.h"
#include "osteoscale/opensim/opensim.h"
#include "osteoscale/opensim/scale_tool.h"
#include "osteoscale/report/opensim_report.h"
#include "osteoscale/cohort/batch.h"
#include "osteoscale/pipeline/pipeline.h"
#include "osteoscale/report/report.h"
#include "osteoscale/scaling/scaling.h"
#include "osteoscale/pipeline/study.h"
#include "osteoscale/core/version.h"
#include "osteoscale/report/model_report.h"
#include "osteoscale/report/transfer_report.h"

#include <fmt/format.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <optional>
#include <string>
#include <vector>

namespace py = pybind11;

namespace osteoscale::python {

namespace {

using Points = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// An (n, 3) C-ordered float64 array is a 3 x n column-major matrix: no copy.
Eigen::Map<const Eigen::Matrix3Xd> mapPoints(const Points& points) {
  if (points.ndim() != 2 || points.shape(1) != 3) {
    throw InvalidArgumentError("points must be an array of shape (n, 3)");
  }
  return {points.data(), 3, static_cast<Eigen::Index>(points.shape(0))};
}

py::array_t<double> toNumpy(const Eigen::Matrix3Xd& m) {
  py::array_t<double> out({static_cast<py::ssize_t>(m.cols()), static_cast<py::ssize_t>(3)});
  std::copy(m.data(), m.data() + m.size(), out.mutable_data());
  return out;
}

LandmarkSet landmarkSet(const std::vector<std::string>& names, const Points& points, const std::optional<Points>& weights,
                        const std::string& origin) {
  std::vector<double> w;
  if (weights) {
    if (weights->ndim() != 1) throw InvalidArgumentError(fmt::format("{}: weights must be a 1-D array", origin));
    w.assign(weights->data(), weights->data() + weights->shape(0));
  }
  return landmarksFromArrays(names, Eigen::Matrix3Xd(mapPoints(points)), w, origin);
}

/// Each warning as (code, severity, message), which the Python package makes an
/// osteoscale.Warning.
py::list warningTuples(const std::vector<Warning>& warnings) {
  py::list out;
  for (const Warning& w : warnings) out.append(py::make_tuple(w.code, std::string(severityName(w.severity)), w.message));
  return out;
}

FitOptions fitOptions(bool rigid, const std::string& reflection, const std::string& mirror_plane) {
  FitOptions o;
  o.mode = rigid ? FitMode::Rigid : FitMode::Similarity;
  o.reflection = parseReflectionMode(reflection);
  o.mirror_plane = parseMirrorPlane(mirror_plane);
  return o;
}

std::optional<ModelKind> modelOf(const std::string& model) {
  if (model == "auto") return std::nullopt;
  return parseModelKind(model);
}

}  // namespace

/// Landmark sets: read, made from arrays, written.
void bindLandmarks(py::module_& m) {
  py::class_<LandmarkSet>(m, "LandmarkSet")
      .def_property_readonly("names",
                             [](const LandmarkSet& s) {
                               std::vector<std::string> out;
                               for (const Landmark& l : s.landmarks) out.push_back(l.name);
                               return out;
                             })
      .def_property_readonly("points",
                             [](const LandmarkSet& s) {
                               Eigen::Matrix3Xd p(3, static_cast<Eigen::Index>(s.landmarks.size()));
                               for (std::size_t i = 0; i < s.landmarks.size(); ++i) p.col(static_cast<Eigen::Index>(i)) = s.landmarks[i].position;
                               return toNumpy(p);
                             })
      .def_property_readonly("weights",
                             [](const LandmarkSet& s) {
                               py::array_t<double> w(static_cast<py::ssize_t>(s.landmarks.size()));
                               for (std::size_t i = 0; i < s.landmarks.size(); ++i) w.mutable_at(static_cast<py::ssize_t>(i)) = s.landmarks[i].weight;
                               return w;
                             })
      .def_property_readonly("unit", [](const LandmarkSet& s) { return std::string(unitName(s.file_unit)); })
      .def_readonly("origin", &LandmarkSet::origin);

  m.def(
      "read_landmarks",
      [](const std::filesystem::path& path, const std::optional<std::string>& units) {
        return readLandmarks(path, std::nullopt, units ? std::optional(parseLengthUnit(*units)) : std::nullopt);
      },
      py::arg("path"), py::arg("units") = py::none());
  m.def(
      "make_landmarks",
      [](const std::vector<std::string>& names, const Points& points, const std::optional<Points>& weights,
         const std::string& origin) { return landmarkSet(names, points, weights, origin); },
      py::arg("names"), py::arg("points"), py::arg("weights") = py::none(), py::arg("origin") = "array");
  m.def(
      "write_landmarks",
      [](const std::filesystem::path& path, const LandmarkSet& set, const std::string& unit) {
        writeLandmarks(path, set, std::nullopt, parseLengthUnit(unit));
      },
      py::arg("path"), py::arg("landmarks"), py::arg("unit") = "mm");
}

/// Meshes, read in any format.
void bindMeshes(py::module_& m) {
  py::class_<TriangleMesh>(m, "TriangleMesh")
      .def_property_readonly("vertices", [](const TriangleMesh& mesh) { return toNumpy(mesh.vertices); })
      .def_property_readonly("faces",
                             [](const TriangleMesh& mesh) {
                               py::array_t<std::int64_t> f({static_cast<py::ssize_t>(mesh.faceCount()), static_cast<py::ssize_t>(3)});
                               for (Eigen::Index i = 0; i < mesh.faceCount(); ++i) {
                                 for (int k = 0; k < 3; ++k) f.mutable_at(i, k) = mesh.faces(k, i);
                               }
                               return f;
                             })
      .def_property_readonly("unit", [](const TriangleMesh& mesh) { return std::string(unitName(mesh.file_unit)); })
      .def_readonly("origin", &TriangleMesh::origin)
      .def_property_readonly("warnings", [](const TriangleMesh& mesh) { return warningTuples(mesh.warnings); });
  m.def(
      "read_mesh",
      [](const std::filesystem::path& path, const std::optional<std::string>& units) {
        return readMesh(path, units ? std::optional(parseLengthUnit(*units)) : std::nullopt);
      },
      py::arg("path"), py::arg("units") = py::none());
}

/// landmarks transfer (landmark_transfer.h): its JSON, the landmarks it placed as a set,
/// and its warnings.
void bindTransfer(py::module_& m) {
  m.def(
      "transfer_landmarks",
      [](const TriangleMesh& subject, const TriangleMesh& atlas, const LandmarkSet& landmarks,
         const std::string& reflection, const std::string& model, const std::optional<std::string>& side_labels) {
        const LandmarkTransferRequest request =
            transferRequest(atlas, landmarks, subject, reflection, model, side_labels.value_or(""));
        LandmarkTransfer transfer;
        {
          py::gil_scoped_release release;
          transfer = transferLandmarks(request);
        }
        return py::make_tuple(landmarkTransferJson(transfer), transfer.landmarkSet("transferred from " + landmarks.origin),
                              warningTuples(transfer.warnings));
      },
      py::arg("subject"), py::arg("atlas"), py::arg("landmarks"), py::arg("reflection"), py::arg("model"),
      py::arg("side_labels"));
}

/// A fit's map, read from its JSON, applied to points.
void bindModels(py::module_& m) {
  py::class_<PointModel>(m, "PointModel")
      .def(py::init([](const std::string& fit_json, const std::string& origin) { return parsePointModel(fit_json, origin); }),
           py::arg("fit_json"), py::arg("origin") = "fit")
      .def("apply",
           [](const PointModel& model, const Points& points) {
             const auto x = mapPoints(points);
             Eigen::Matrix3Xd y;
             {
               py::gil_scoped_release release;  // a spline over a mesh takes a while
               y = model.apply(Eigen::Matrix3Xd(x));
             }
             return toNumpy(y);
           })
      .def_property_readonly("kind", [](const PointModel& model) { return std::string(modelKindName(model.kind)); })
      .def_property_readonly("mirrored", &PointModel::mirrored);
}

/// The fit of one bone (fit_bone.h) and leave-one-out.
void bindFit(py::module_& m) {
  m.def(
      "fit",
      [](const LandmarkSet& source, const LandmarkSet& target, bool rigid, const std::string& reflection,
         const std::string& mirror_plane, const std::string& model, std::optional<double> fle, bool refine,
         const TriangleMesh* source_mesh, const TriangleMesh* target_mesh, double trim, double landmark_weight) {
        BoneFitRequest request;
        request.fit = fitOptions(rigid, reflection, mirror_plane);
        request.model = modelOf(model);
        request.fle = fle;
        request.refine_surface = refine;
        request.source_mesh = source_mesh;
        request.target_mesh = target_mesh;
        request.refinement.trim = trim;
        request.refinement.landmark_weight = landmark_weight;
        request.provenance = {source.origin, target.origin};
        FormattedBoneFit outcome;
        {
          py::gil_scoped_release release;
          outcome = fitAndFormatBone(matchLandmarks(source, target), request);
        }
        return py::make_tuple(outcome.json, outcome.text, warningTuples(boneFitWarnings(outcome.bone)));
      },
      py::arg("source"), py::arg("target"), py::arg("rigid"), py::arg("reflection"), py::arg("mirror_plane"),
      py::arg("model"), py::arg("fle"), py::arg("refine"), py::arg("source_mesh"), py::arg("target_mesh"), py::arg("trim"),
      py::arg("landmark_weight"));

  m.def(
      "leave_one_out",
      [](const LandmarkSet& source, const LandmarkSet& target, bool rigid, const std::string& reflection,
         const std::string& mirror_plane, const std::string& model, std::optional<double> fle, double flag_factor,
         double flag_min) {
        CrossValidationOptions options;
        options.fit = fitOptions(rigid, reflection, mirror_plane);
        options.fle = fle;
        options.flag_factor = flag_factor;
        options.flag_min_distance = flag_min;
        const ModelKind kind = parseModelKind(model);
        if (kind == ModelKind::TpsSurface) {
          throw InvalidArgumentError("leave_one_out has no meshes for tps-surface: use fit(..., model=\"tps-surface\", "
                                     "refine=\"surface\"), which cross-validates every model it fits");
        }
        const LandmarkPairs pairs = matchLandmarks(source, target);
        return formatCrossValidationJson(leaveOneOutModel(pairs, kind, options));
      },
      py::arg("source"), py::arg("target"), py::arg("rigid"), py::arg("reflection"), py::arg("mirror_plane"),
      py::arg("model"), py::arg("fle"), py::arg("flag_factor"), py::arg("flag_min"));
}

/// The scaled atlas.
/// The scaled atlas's JSON, CSV and warnings, as `scale` writes and prints them.
py::tuple scaledAtlasOutputs(const AtlasTable& atlas, const std::map<std::string, std::string>& fit_jsons,
                             bool keep_unmapped, bool only_fitted, const std::optional<std::string>& side_labels,
                             double attachment_sd) {
  std::map<std::string, BoneMapping> bones;
  for (const auto& [body, text] : fit_jsons) bones[body] = parseBoneMapping(text, "fit of " + body);
  ScalingOptions options;
  options.keep_unmapped = keep_unmapped;
  options.only_fitted = only_fitted;
  options.attachment_sd = attachment_sd;
  if (side_labels) options.side_labels = SideLabels::parse(*side_labels);
  const ScaledAtlas scaled = scaleAtlas(atlas, bones, options);
  return py::make_tuple(formatScaledAtlasJson(scaled), formatScaledAtlasCsv(scaled, LengthUnit::Millimetre),
                        warningTuples(scaled.warnings));
}

std::optional<LengthUnit> unitOf(const std::optional<std::string>& units) {
  return units ? std::optional(parseLengthUnit(*units)) : std::nullopt;
}

/// The scaled atlas, from an atlas file or from a table's CSV text (a DataFrame's, made in
/// memory by the Python layer).
void bindScaling(py::module_& m) {
  m.def(
      "scale_atlas",
      [](const std::filesystem::path& atlas_path, const std::map<std::string, std::string>& fit_jsons,
         const std::optional<std::string>& units, bool keep_unmapped, bool only_fitted,
         const std::optional<std::string>& side_labels, double attachment_sd) {
        return scaledAtlasOutputs(readAtlas(atlas_path, unitOf(units)), fit_jsons, keep_unmapped, only_fitted,
                                  side_labels, attachment_sd);
      },
      py::arg("atlas"), py::arg("fits"), py::arg("units"), py::arg("keep_unmapped"), py::arg("only_fitted"),
      py::arg("side_labels"), py::arg("attachment_sd"));
  m.def(
      "scale_atlas_table",
      [](const std::string& csv_text, const std::map<std::string, std::string>& fit_jsons,
         const std::optional<std::string>& units, bool keep_unmapped, bool only_fitted,
         const std::optional<std::string>& side_labels, double attachment_sd) {
        return scaledAtlasOutputs(parseAtlasCsv(csv_text, "atlas table", unitOf(units)), fit_jsons, keep_unmapped,
                                  only_fitted, side_labels, attachment_sd);
      },
      py::arg("csv_text"), py::arg("fits"), py::arg("units"), py::arg("keep_unmapped"), py::arg("only_fitted"),
      py::arg("side_labels"), py::arg("attachment_sd"));
}

/// A study, run.
void bindStudies(py::module_& m) {
  m.def(
      "run_study",
      [](const std::filesystem::path& path, const std::optional<std::filesystem::path>& output, bool render) {
        Study study = readStudy(path);
        RunOptions options;
        options.output = output;
        options.render = render;
        options.command = {"python", "osteoscale.run_study", path.string()};
        RunResult result;
        {
          py::gil_scoped_release release;
          result = runStudy(study, options);
        }
        py::dict out;
        out["output"] = result.output;
        out["summary"] = result.summary;
        out["warnings"] = warningTuples(result.warnings);
        out["notes"] = result.notes;
        out["wrote_model"] = result.wrote_model;
        const auto seconds = [](const std::vector<std::pair<std::string, double>>& entries) {
          py::dict timings;
          for (const auto& [name, value] : entries) timings[py::str(name)] = value;
          return timings;
        };
        out["timings"] = seconds(result.timings);
        out["render_timings"] = seconds(result.render_timings);
        return out;
      },
      py::arg("path"), py::arg("output"), py::arg("render"));
}

/// Cohorts: batch, and a simulated cohort with a known truth.
void bindCohorts(py::module_& m) {
  m.def(
      "batch",
      [](const std::filesystem::path& study_template, const std::filesystem::path& manifest_path,
         const std::filesystem::path& output, unsigned jobs, std::size_t shard_index, std::size_t shard_count, bool render,
         bool force) {
        const StudyTemplate templ(study_template);
        const Manifest manifest = readManifest(manifest_path);
        BatchOptions options;
        options.output = output;
        options.jobs = jobs;
        options.shard_index = shard_index;
        options.shard_count = shard_count;
        options.render = render;
        options.force = force;
        options.command = {"python", "osteoscale.batch", study_template.string(), manifest_path.string()};
        BatchResult result;
        {
          py::gil_scoped_release release;
          result = runBatch(templ, manifest, options);
        }
        py::list subjects;
        for (const SubjectOutcome& s : result.subjects) {
          py::dict row;
          row["subject"] = s.subject;
          row["status"] = subjectStatusName(s.status);
          row["error"] = s.error.empty() ? py::object(py::none()) : py::object(py::str(s.error));
          py::dict timings;
          for (const auto& [stage, seconds] : s.timings) timings[py::str(stage)] = seconds;
          row["timings"] = timings;
          row["seconds"] = s.seconds;
          row["warnings"] = warningTuples(s.warnings);
          subjects.append(row);
        }
        return subjects;
      },
      py::arg("template"), py::arg("manifest"), py::arg("output"), py::arg("jobs"), py::arg("shard_index"),
      py::arg("shard_count"), py::arg("render"), py::arg("force"));

  m.def(
      "simulate_cohort",
      [](std::size_t subjects, std::uint64_t seed, double noise, double bow, const std::filesystem::path& specimens,
         const std::filesystem::path& output) {
        CohortSimulation simulation;
        simulation.subjects = subjects;
        simulation.seed = seed;
        simulation.landmark_noise = noise;
        simulation.max_bow = bow;
        simulation.specimens = specimens;
        simulation.output = output;
        py::gil_scoped_release release;
        simulateCohort(simulation);
      },
      py::arg("subjects"), py::arg("seed"), py::arg("noise"), py::arg("bow"), py::arg("specimens"), py::arg("output"));
}

/// OpenSim's Scale Tool and the default pose's musculotendon lengths (docs/opensim.md).
void bindOpenSim(py::module_& m) {
  m.def(
      "scale_model",
      [](const std::filesystem::path& model, const std::map<std::string, std::array<double, 3>>& factors,
         const std::optional<double>& subject_mass, const std::string& inertia,
         const std::optional<std::filesystem::path>& output) {
        ModelScalingOptions options;
        for (const auto& [body, f] : factors) options.bodies[body] = BodyScaling::factors({f[0], f[1], f[2]});
        options.subject_mass = subject_mass;
        options.inertia = parseInertiaRule(inertia);
        const ScaledMechanics scaled = scaleModelMechanics(readOsimModel(model), options);
        if (output) {
          checkOutputsAreNotInputs({*output}, {model});
          writeFilesAtomically({{*output, scaled.text}});
        }
        return py::make_tuple(scaled.text, formatScaledMechanicsJson(scaled),
                              formatScaledMechanics(scaled, options), warningTuples(scaled.warnings));
      },
      py::arg("model"), py::arg("factors"), py::arg("subject_mass"), py::arg("inertia"), py::arg("output"));
  m.def(
      "model_lengths",
      [](const std::filesystem::path& model) {
        const OsimModel parsed = readOsimModel(model);
        return formatMusculotendonLengthsJson(measurePose(parsed, readMechanics(parsed), {}, {}), model.string());
      },
      py::arg("model"));
}

}  // namespace osteoscale::python

PYBIND11_MODULE(_osteoscale, m) {
  using namespace osteoscale;
  using namespace osteoscale::python;
  m.doc() = "The native part of osteoscale: the library's calls on numpy arrays (see the osteoscale package).";
  py::register_exception<Error>(m, "Error", PyExc_ValueError);
  m.attr("__version__") = OSTEOSCALE_VERSION;
  m.attr("version") = version();  // with the git describe, as every JSON output gives it

  bindLandmarks(m);
  bindMeshes(m);
  bindTransfer(m);
  bindModels(m);
  bindFit(m);
  bindScaling(m);
  bindOpenSim(m);
  bindStudies(m);
  bindCohorts(m);
}
