#pragma once
/// @file study.h
/// Study files: what `osteoscale run` scales onto what, in TOML or JSON. Every key, with
/// an example, is in docs/study-format.md. Paths are relative to the study file; unknown
/// keys are errors, so a typo never passes silently.

#include "osteoscale/fit/fit.h"
#include "osteoscale/models/models.h"
#include "osteoscale/meshio/landmark_rules.h"
#include "osteoscale/scaling/scaling.h"

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace osteoscale {

/// One side (specimen or subject) of one bone.
struct BoneSource {
  /// A landmark derivation file (`derivation = ...`); loadDerivations() then fills in
  /// mesh, landmarks, rules, units and frame from it.
  std::filesystem::path derivation;
  std::filesystem::path rules;                 ///< the derivation's rule file, if any
  std::filesystem::path mesh;                  ///< may be empty: no mesh
  /// Further meshes of the same body (`mesh = ["tibia.vtp", "fibula.vtp"]`), drawn and
  /// measured with it as one surface. An .osim atlas adds its body's other geometry.
  std::vector<std::filesystem::path> extra_meshes;
  std::filesystem::path landmarks;
  /// `landmarks = "transfer"` (subject only): the specimen's landmarks are transferred onto
  /// this side's mesh by landmarks transfer (landmark_transfer.h), with no file of its own.
  bool transfer_landmarks = false;
  std::optional<LengthUnit> units;             ///< of both files, when they do not say
  std::optional<LengthUnit> mesh_units;        ///< of the meshes alone (`mesh_units`), over units
  std::string side;                            ///< "left", "right" or empty
  std::optional<AnatomicalFrame> frame;        ///< for the views of the images (from a derivation)
  bool align_long_axis = false;
};

struct StudyBone {
  std::string body;  ///< the atlas body name
  BoneSource specimen;
  BoneSource subject;
  FitOptions fit;
  /// `refine = "surface"`: the landmark fit refined by the two bones' meshes
  /// (docs/registration.md); both sides need a mesh.
  bool refine_surface = false;
  /// `model = ...` (docs/models.md): similarity (the default), affine, tps, tps-surface
  /// (needs refine = "surface"), or auto (std::nullopt: chosen by leave-one-out).
  std::optional<ModelKind> model = ModelKind::Similarity;
};

struct Study {
  std::filesystem::path file;
  std::string name;
  std::string description;
  std::filesystem::path output;
  std::filesystem::path atlas;            ///< `[atlas] table` (CSV) or `model` (.osim)
  std::optional<LengthUnit> atlas_units;
  ScalingOptions scaling;
  /// `[atlas] subject_mass`, kg: the scaled model's mass, distributed as the atlas model's.
  std::optional<double> subject_mass;
  double flag_factor = 0.0;
  double flag_min_distance = 1.0;       ///< mm
  /// `[crossval] fle`: the RMS picking error the user knows, mm; else leave-one-out measures it.
  std::optional<double> fle;
  double surface_warning_distance = 2.0;  ///< mm: landmarks farther from their mesh are a warning
  /// `[images] label_muscles = [...]`: the muscles whose attachments are labelled (all when empty).
  std::vector<std::string> label_muscles;
  std::vector<StudyBone> bones;
};

/// Reads a study file (.toml, or .json with comments) and the derivation files it names:
/// parseStudy() then loadDerivations().
/// @throws ParseError naming the file, the line where known, and the offending key
Study readStudy(const std::filesystem::path& path);

/// Parses study text as if read from @p path (which names it in messages and anchors its
/// relative paths); JSON when @p path ends in .json, TOML otherwise. Reads nothing from
/// disk: bones given by a derivation keep only its path. Bone names become file names, so
/// they must be plain names (checkFileNameComponent()). @throws ParseError
Study parseStudy(std::string_view text, const std::filesystem::path& path);

/// How the images name a bone: "subject left tibia; atlas tibia_r, mirrored", its kind
/// being the atlas body's name without its side tokens (r, l, right, left).
std::string boneTitle(const StudyBone& bone, bool mirrored);

/// Reads the derivation file of every bone side that names one, and fills in its mesh,
/// landmarks, rules, units and anatomical frame. @throws ParseError, IoError
void loadDerivations(Study& study);

/// Every file a study reads: the study, the atlas, and per bone side the mesh, landmarks,
/// derivation and rules. No output may be one of them, or hold one.
std::vector<std::filesystem::path> studyInputs(const Study& study);

}  // namespace osteoscale
