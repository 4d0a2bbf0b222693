// Study files in TOML (toml++) or JSON (nlohmann, comments allowed). Both are read into
// one JSON document, keeping TOML's line numbers by key path, and checked once.

#include "osteoscale/pipeline/study.h"
#include "osteoscale/opensim/opensim.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "core/json_input.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <cmath>
#include <map>
#include <set>

namespace osteoscale {

namespace {

namespace fs = std::filesystem;

/// The document and where each key path was written (TOML only).
struct Document {
  std::string origin;
  nlohmann::json root;
  std::map<std::string, std::size_t> lines;

  [[noreturn]] void fail(const std::string& path, const std::string& what) const {
    const auto line = lines.find(path);
    throw ParseError(origin, line == lines.end() ? 0 : line->second, fmt::format("'{}': {}", path, what));
  }
};

nlohmann::json fromToml(const toml::node& node, const std::string& path, std::map<std::string, std::size_t>& lines) {
  lines[path] = node.source().begin.line;
  if (const toml::table* table = node.as_table()) {
    nlohmann::json object = nlohmann::json::object();
    for (const auto& [key, value] : *table) {
      const std::string child = path.empty() ? std::string(key.str()) : path + "." + std::string(key.str());
      object[std::string(key.str())] = fromToml(value, child, lines);
    }
    return object;
  }
  if (const toml::array* array = node.as_array()) {
    nlohmann::json list = nlohmann::json::array();
    for (std::size_t i = 0; i < array->size(); ++i) list.push_back(fromToml((*array)[i], fmt::format("{}[{}]", path, i), lines));
    return list;
  }
  if (const auto* s = node.as_string()) return s->get();
  if (const auto* i = node.as_integer()) return i->get();
  if (const auto* f = node.as_floating_point()) return f->get();
  if (const auto* b = node.as_boolean()) return b->get();
  return nullptr;  // dates and times: not used by studies
}

Document load(std::string_view text, const fs::path& file) {
  Document doc;
  doc.origin = file.string();
  if (file.extension() == ".json") {
    doc.root = parseJsonInput(text, doc.origin, /*comments=*/true);
  } else {
    try {
      doc.root = fromToml(toml::parse(text, std::string_view(doc.origin)), "", doc.lines);
    } catch (const toml::parse_error& e) {
      throw ParseError(doc.origin, e.source().begin.line, fmt::format("not valid TOML: {}", e.description()));
    }
  }
  if (!doc.root.is_object()) throw ParseError(doc.origin, 0, "a study must be a table (object) of keys");
  return doc;
}

void allowOnly(const Document& doc, const nlohmann::json& object, const std::string& path,
               const std::set<std::string>& keys) {
  for (const auto& [key, value] : object.items()) {
    if (keys.count(key) == 0) {
      std::string known;
      for (const std::string& k : keys) known += (known.empty() ? "" : ", ") + k;
      doc.fail(path.empty() ? key : path + "." + key, fmt::format("unknown key (known here: {})", known));
    }
  }
}

/// @p relative resolved against @p folder, without "a/../" detours.
fs::path resolved(const fs::path& folder, const std::string& relative) { return (folder / relative).lexically_normal(); }

std::string stringAt(const Document& doc, const nlohmann::json& object, const std::string& path, const char* key,
                     bool required, const std::string& fallback = "") {
  const std::string full = path.empty() ? key : path + "." + key;
  if (!object.contains(key)) {
    if (required) doc.fail(full, "missing");
    return fallback;
  }
  if (!object[key].is_string()) doc.fail(full, "must be a string");
  return object[key].get<std::string>();
}

double numberAt(const Document& doc, const nlohmann::json& object, const std::string& path, const char* key,
                double fallback) {
  if (!object.contains(key)) return fallback;
  if (!object[key].is_number()) doc.fail(path + "." + key, "must be a number");
  return object[key].get<double>();
}

bool boolAt(const Document& doc, const nlohmann::json& object, const std::string& path, const char* key) {
  if (!object.contains(key)) return false;
  if (!object[key].is_boolean()) doc.fail(path + "." + key, "must be true or false");
  return object[key].get<bool>();
}

template <typename Parse>
auto parsed(const Document& doc, const std::string& path, Parse parse) {
  try {
    return parse();
  } catch (const InvalidArgumentError& e) {
    doc.fail(path, e.what());
  }
}

BoneSource boneSource(const Document& doc, const nlohmann::json& object, const std::string& path, const fs::path& folder) {
  if (!object.is_object()) doc.fail(path, "must be a table");
  allowOnly(doc, object, path, {"derivation", "mesh", "landmarks", "units", "mesh_units", "side"});
  BoneSource source;
  if (object.contains("derivation")) {
    if (object.contains("mesh") || object.contains("landmarks")) {
      doc.fail(path, "give either a derivation or mesh and landmarks, not both");
    }
    source.derivation = resolved(folder, stringAt(doc, object, path, "derivation", true));
  } else {
    const std::string landmarks = stringAt(doc, object, path, "landmarks", true);
    source.transfer_landmarks = landmarks == "transfer";
    if (!source.transfer_landmarks) source.landmarks = resolved(folder, landmarks);
    if (object.contains("mesh") && object["mesh"].is_array()) {
      // Several meshes of one body: the first is the bone, the others drawn with it.
      const nlohmann::json& list = object["mesh"];
      if (list.empty()) doc.fail(path + ".mesh", "an empty list; give at least one mesh, or leave the key out");
      for (std::size_t i = 0; i < list.size(); ++i) {
        if (!list[i].is_string()) doc.fail(fmt::format("{}.mesh[{}]", path, i), "must be a string");
        const fs::path mesh = resolved(folder, list[i].get<std::string>());
        if (i == 0) source.mesh = mesh;
        else source.extra_meshes.push_back(mesh);
      }
    } else {
      const std::string mesh = stringAt(doc, object, path, "mesh", false);
      if (!mesh.empty()) source.mesh = resolved(folder, mesh);
    }
  }
  const std::string units = stringAt(doc, object, path, "units", false);
  if (!units.empty()) source.units = parsed(doc, path + ".units", [&] { return parseLengthUnit(units); });
  const std::string mesh_units = stringAt(doc, object, path, "mesh_units", false);
  if (!mesh_units.empty()) {
    if (!source.derivation.empty()) doc.fail(path + ".mesh_units", "a derivation states its mesh's unit itself");
    source.mesh_units = parsed(doc, path + ".mesh_units", [&] { return parseLengthUnit(mesh_units); });
  }
  source.side = stringAt(doc, object, path, "side", false);
  if (!source.side.empty() && source.side != "left" && source.side != "right") {
    doc.fail(path + ".side", fmt::format("'{}' is neither left nor right", source.side));
  }
  return source;
}

}  // namespace

void loadDerivations(Study& study) {
  for (StudyBone& bone : study.bones) {
    for (auto& [side, source] : {std::pair<const char*, BoneSource*>{"specimen", &bone.specimen},
                                 std::pair<const char*, BoneSource*>{"subject", &bone.subject}}) {
      if (source->derivation.empty()) continue;
      const LandmarkDerivation d = readLandmarkDerivation(source->derivation);
      if (source->units && *source->units != d.output_unit) {
        throw ParseError(study.file.string(), 0,
                         fmt::format("'{}.{}.units': {} contradicts the derivation's unit, {}", side, bone.body,
                                     unitName(*source->units), unitName(d.output_unit)));
      }
      const std::string frame_side = d.frame.side();
      if (!source->side.empty() && source->side != frame_side) {
        throw ParseError(study.file.string(), 0,
                         fmt::format("'{}.{}.side' is {}, but the frame of its derivation '{}' is a {} bone's "
                                     "(lateral = anterior x superior for a right bone, its opposite for a left one): "
                                     "fix the side, or the derivation's [frame] lateral",
                                     side, bone.body, source->side, source->derivation.string(), frame_side));
      }
      source->mesh = d.mesh;
      source->landmarks = d.output;
      source->rules = d.rules;
      source->units = d.output_unit;
      source->mesh_units = d.mesh_unit;  // the derivation's mesh may be in another unit than its landmarks
      source->frame = d.frame;
      source->align_long_axis = d.align_long_axis;
    }
  }
}

std::vector<fs::path> studyInputs(const Study& study) {
  std::vector<fs::path> inputs{study.file, study.atlas};
  for (const StudyBone& bone : study.bones) {
    for (const BoneSource* source : {&bone.specimen, &bone.subject}) {
      for (const fs::path* p : {&source->mesh, &source->landmarks, &source->derivation, &source->rules}) {
        if (!p->empty()) inputs.push_back(*p);
      }
      inputs.insert(inputs.end(), source->extra_meshes.begin(), source->extra_meshes.end());
    }
  }
  return inputs;
}

Study readStudy(const fs::path& path) {
  Study study = parseStudy(readFile(path), path);
  loadDerivations(study);
  return study;
}

namespace {

/// [atlas]: the table or model, its unit, and the scaling options.
void parseAtlasSection(const Document& doc, const fs::path& folder, Study& study) {
  const nlohmann::json& root = doc.root;
  if (!root.contains("atlas") || !root["atlas"].is_object()) doc.fail("atlas", "missing table [atlas]");
  const nlohmann::json& atlas = root["atlas"];
  allowOnly(doc, atlas, "atlas",
            {"table", "model", "units", "keep_unmapped", "only_fitted", "side_labels", "subject_mass", "attachment_sd"});
  if (atlas.contains("table") == atlas.contains("model")) {
    doc.fail("atlas", "give either table (an attachment CSV) or model (an OpenSim .osim), and only one");
  }
  const bool model = atlas.contains("model");
  study.atlas = resolved(folder, stringAt(doc, atlas, "atlas", model ? "model" : "table", true));
  if (model != isOsimPath(study.atlas)) {
    doc.fail(model ? "atlas.model" : "atlas.table",
             model ? "must name an OpenSim model (.osim)" : "names an OpenSim model: give it as model = \"...\"");
  }
  const std::string atlas_units = stringAt(doc, atlas, "atlas", "units", false);
  if (!atlas_units.empty()) study.atlas_units = parsed(doc, "atlas.units", [&] { return parseLengthUnit(atlas_units); });
  if (model && study.atlas_units && *study.atlas_units != LengthUnit::Metre) {
    doc.fail("atlas.units", "OpenSim models are in metres");
  }
  study.scaling.keep_unmapped = boolAt(doc, atlas, "atlas", "keep_unmapped");
  study.scaling.only_fitted = boolAt(doc, atlas, "atlas", "only_fitted");
  if (atlas.contains("subject_mass")) {
    if (!model) doc.fail("atlas.subject_mass", "needs an OpenSim model as the atlas, whose masses it sets");
    study.subject_mass = numberAt(doc, atlas, "atlas", "subject_mass", 0.0);
    if (!(*study.subject_mass > 0.0) || !std::isfinite(*study.subject_mass)) {
      doc.fail("atlas.subject_mass", "must be a positive number of kg");
    }
  }
  if (atlas.contains("attachment_sd")) {
    study.scaling.attachment_sd = numberAt(doc, atlas, "atlas", "attachment_sd", 0.0);
    if (!(study.scaling.attachment_sd >= 0.0) || !std::isfinite(study.scaling.attachment_sd)) {
      doc.fail("atlas.attachment_sd", "must be a number of mm, 0 or more (the attachments' anatomical spread)");
    }
  }
  const std::string labels = stringAt(doc, atlas, "atlas", "side_labels", false);
  if (!labels.empty()) study.scaling.side_labels = parsed(doc, "atlas.side_labels", [&] { return SideLabels::parse(labels); });
}

/// [fit.<body>]: its mode, reflection, mirror plane, refinement and model.
void parseFitSection(const Document& doc, const nlohmann::json& fit, const std::string& fit_path, StudyBone& bone) {
  if (!fit.is_object()) doc.fail(fit_path, "must be a table");
  allowOnly(doc, fit, fit_path, {"mode", "reflection", "mirror_plane", "refine", "model"});
  const std::string model_name = stringAt(doc, fit, fit_path, "model", false, "similarity");
  bone.model = model_name == "auto" ? std::nullopt
                                    : std::optional<ModelKind>(
                                          parsed(doc, fit_path + ".model", [&] { return parseModelKind(model_name); }));
  const std::string refine = stringAt(doc, fit, fit_path, "refine", false, "none");
  if (refine != "none" && refine != "surface") {
    doc.fail(fit_path + ".refine", fmt::format("'{}' is neither surface nor none", refine));
  }
  bone.refine_surface = refine == "surface";
  const std::string mode = stringAt(doc, fit, fit_path, "mode", false, "similarity");
  const std::string reflection = stringAt(doc, fit, fit_path, "reflection", false, "forbid");
  const std::string plane = stringAt(doc, fit, fit_path, "mirror_plane", false, "x");
  bone.fit.mode = parsed(doc, fit_path + ".mode", [&] { return parseFitMode(mode); });
  bone.fit.reflection = parsed(doc, fit_path + ".reflection", [&] { return parseReflectionMode(reflection); });
  bone.fit.mirror_plane = parsed(doc, fit_path + ".mirror_plane", [&] { return parseMirrorPlane(plane); });
  if (bone.model == ModelKind::TpsSurface && !bone.refine_surface) {
    doc.fail(fit_path + ".model", "tps-surface is driven by the surface refinement's correspondences: add refine = \"surface\"");
  }
}

/// [specimen.<body>], [subject.<body>] and [fit.<body>]: every bone, on both sides.
void parseBones(const Document& doc, const fs::path& folder, Study& study) {
  const nlohmann::json& root = doc.root;
  for (const char* table : {"specimen", "subject"}) {
    if (!root.contains(table) || !root[table].is_object() || root[table].empty()) {
      doc.fail(table, fmt::format("missing: give [{}.<body>] for every bone to fit", table));
    }
  }
  for (const auto& [body, specimen] : root["specimen"].items()) {
    StudyBone bone;
    bone.body = body;
    const std::string name = body;  // a structured binding cannot be captured in C++17
    parsed(doc, "specimen." + name, [&] {
      checkFileNameComponent(name, "bone");
      return 0;
    });
    bone.specimen = boneSource(doc, specimen, "specimen." + body, folder);
    if (!root["subject"].contains(body)) doc.fail("subject." + body, "missing: the specimen has this bone, the subject not");
    bone.subject = boneSource(doc, root["subject"][body], "subject." + body, folder);
    if (bone.specimen.transfer_landmarks) {
      doc.fail("specimen." + body + ".landmarks", "\"transfer\" is for the subject: the specimen's landmarks are what is transferred");
    }
    if (bone.subject.transfer_landmarks && (bone.subject.mesh.empty() || (bone.specimen.mesh.empty() &&
                                                                          bone.specimen.derivation.empty()))) {
      doc.fail("subject." + body + ".landmarks",
               "\"transfer\" places the specimen's landmarks on the subject's mesh: both sides need a mesh");
    }
    if (root.contains("fit") && root["fit"].contains(body)) parseFitSection(doc, root["fit"][body], "fit." + body, bone);
    study.bones.push_back(bone);
  }
  for (const auto& [body, subject] : root["subject"].items()) {
    if (!root["specimen"].contains(body)) doc.fail("specimen." + body, "missing: the subject has this bone, the specimen not");
  }
  if (root.contains("fit")) {
    for (const auto& [body, fit] : root["fit"].items()) {
      if (!root["specimen"].contains(body)) doc.fail("fit." + body, "names a bone that is not in [specimen]");
    }
  }
}

/// [crossval], [images] and [checks].
void parseSettings(const Document& doc, Study& study) {
  const nlohmann::json& root = doc.root;
  if (root.contains("crossval")) {
    const nlohmann::json& crossval = root["crossval"];
    allowOnly(doc, crossval, "crossval", {"flag_factor", "flag_min", "fle"});
    if (crossval.contains("fle")) {
      study.fle = numberAt(doc, crossval, "crossval", "fle", 0.0);
      if (!(*study.fle > 0.0) || !std::isfinite(*study.fle)) doc.fail("crossval.fle", "must be a positive number of mm");
    }
    study.flag_factor = numberAt(doc, crossval, "crossval", "flag_factor", 0.0);
    study.flag_min_distance = numberAt(doc, crossval, "crossval", "flag_min", 1.0);
    if (!(study.flag_factor >= 0.0)) doc.fail("crossval.flag_factor", "must not be negative (0: off)");
    if (!(study.flag_min_distance >= 0.0)) doc.fail("crossval.flag_min", "must not be negative");
  }
  if (root.contains("images")) {
    const nlohmann::json& images = root["images"];
    allowOnly(doc, images, "images", {"label_muscles"});
    if (images.contains("label_muscles")) {
      const nlohmann::json& list = images["label_muscles"];
      if (!list.is_array()) doc.fail("images.label_muscles", "must be a list of muscle names");
      for (std::size_t i = 0; i < list.size(); ++i) {
        if (!list[i].is_string()) doc.fail(fmt::format("images.label_muscles[{}]", i), "must be a string");
        study.label_muscles.push_back(list[i].get<std::string>());
      }
    }
  }
  if (root.contains("checks")) {
    const nlohmann::json& checks = root["checks"];
    allowOnly(doc, checks, "checks", {"surface_distance"});
    study.surface_warning_distance = numberAt(doc, checks, "checks", "surface_distance", 2.0);
  }
}

}  // namespace

Study parseStudy(std::string_view text, const fs::path& path) {
  const Document doc = load(text, path);
  const nlohmann::json& root = doc.root;
  const fs::path folder = path.parent_path();  // study paths are relative to the study file
  allowOnly(doc, root, "", {"name", "description", "output", "atlas", "specimen", "subject", "fit", "crossval", "checks", "images"});
  Study study;
  study.file = path;
  study.name = stringAt(doc, root, "", "name", true);
  study.description = stringAt(doc, root, "", "description", false);
  study.output = resolved(folder, stringAt(doc, root, "", "output", true));
  if (study.output.filename().empty() || study.output.filename() == "..") {
    study.output = study.output.parent_path();  // "out/" names the folder out
  }
  parseAtlasSection(doc, folder, study);
  parseBones(doc, folder, study);
  parseSettings(doc, study);
  return study;
}

}  // namespace osteoscale
