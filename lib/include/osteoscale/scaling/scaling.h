#pragma once
/// @file scaling.h
/// Osteometric scaling of a muscle attachment atlas: every origin, insertion and via
/// point is mapped with the fit of the bone it lies on (Challis 1995, Application 2), with
/// a predicted error at each mapped point and side labels swapped where a fit mirrors.
///
/// Atlas CSV: the columns of OpenSim's gait2392 table,
///   muscle,body,origin_x,origin_y,origin_z,insertion_x,insertion_y,insertion_z,insertion_body
/// plus optional via points `via<k>_x, via<k>_y, via<k>_z, via<k>_body` (k = 1, 2, ...; an
/// empty via body means the muscle has no k-th via point). Further columns are kept as
/// they are. The unit is stated by a `# unit: m` line or declared.

#include "osteoscale/core/warning.h"
#include "osteoscale/models/models.h"
#include "osteoscale/fit/fit.h"
#include "osteoscale/fit/map_error.h"
#include "osteoscale/core/units.h"

#include <Eigen/Core>

#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace osteoscale {

/// One point of a muscle path.
struct AtlasPoint {
  std::string role;   ///< "origin", "insertion" or "via<k>"
  std::string body;   ///< the bone it lies on
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< mm, in that bone's frame
  /// A point a scaled table left out (its `<role>_frame` says "omitted" and its
  /// coordinates are empty): carried through as omitted, never mapped.
  bool omitted = false;
};

/// One muscle: its points in path order (origin, vias, insertion) and the other columns.
struct AtlasMuscle {
  std::string name;
  std::vector<AtlasPoint> points;
  std::size_t line = 0;                          ///< where it was read, for messages
  std::vector<std::string> extra_values;         ///< one per AtlasTable::extra_columns
};

struct AtlasTable {
  std::string origin;
  LengthUnit file_unit = LengthUnit::Millimetre;
  std::vector<std::string> extra_columns;  ///< columns kept as they are, in file order
  std::size_t via_points = 0;              ///< the number of via columns groups in the file
  std::vector<AtlasMuscle> muscles;
  /// Further bodies the atlas knows beyond those its points lie on (an OpenSim model's
  /// whole BodySet), so that a fit may name any of them.
  std::vector<std::string> other_bodies;

  /// Every body the atlas knows: those of its points, then other_bodies; each once.
  std::vector<std::string> bodies() const;
};

/// Refuses a fitted body that the atlas does not know: a misspelling (`tibia_rr`) would
/// otherwise map nothing and write the atlas back unchanged.
/// @throws InvalidArgumentError naming the body, the nearest names, and the atlas
void checkAtlasBodies(const AtlasTable& atlas, const std::vector<std::string>& fitted);

/// Parses an atlas table. @throws ParseError naming file, line, muscle and column for a
/// missing column, a non-numeric or non-finite coordinate, an empty body, a duplicate muscle.
AtlasTable parseAtlasCsv(std::string_view text, const std::string& origin,
                         std::optional<LengthUnit> declared_unit = std::nullopt);
/// Reads an atlas file; see parseAtlasCsv().
AtlasTable readAtlasCsv(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit = std::nullopt);

/// What the mapping of one bone needs: its transform, whether it mirrors, and the error
/// model for predicted TRE (the source-side fiducial configuration and an FLE estimate).
struct BoneMapping {
  SimilarityTransform transform;  ///< the similarity fit, specimen bone frame -> subject bone frame
  /// The map the points go through: the similarity above, or the model a fit chose
  /// (models.h: affine, thin-plate spline).
  PointModel model;
  bool mirrored = false;  ///< the model's linear part has det < 0
  FiducialConfiguration fiducials;
  double fle = 0.0;  ///< RMS fiducial localisation error, mm (estimated from the fit residual)
  /// The FLE of the predicted error, mm (docs/math.md, "Predicted error"): measured by
  /// leave-one-out, or given; NaN when neither is known.
  double error_fle = std::numeric_limits<double>::quiet_NaN();
  std::string error_fle_source;  ///< "leave-one-out" or "given"
  double rms = 0.0;  ///< the fit's RMS residual, mm
  /// What the two surfaces say of the map's error (map_error.h), when both meshes were
  /// given; empty otherwise.
  SurfaceErrorModel surface_error;

  /// From a fit: its transform, and its landmarks' configuration and residual.
  static BoneMapping fromFit(const FitResult& fit);

  /// @p x through the bone's map: the similarity `transform` (with the FWM error of
  /// `fiducials`), or `model` when it is another kind.
  Eigen::Vector3d apply(const Eigen::Vector3d& x) const;
  /// (TRE / FLE)^2 at specimen point @p x (PointModel::treFactor2()).
  double treFactor2(const Eigen::Vector3d& x) const;
  /// The map's linear part: s R, or the model's.
  Eigen::Matrix3d linearPart() const;
  /// The error of the map at specimen point @p x (docs/math.md, "The error of the map at a
  /// mapped point"): the surface error model's, when there is one; else the landmarks'
  /// bound error_fle (TRE / FLE)^(1/2) (ModelKind::TpsSurface: error_fle), marked
  /// extrapolated where TRE / FLE exceeds 1 (beyond the landmarks' hull).
  MapError mapError(const Eigen::Vector3d& x) const;
  /// "surfaces", "landmarks", or "" when neither (no error FLE).
  std::string mapErrorSource() const;
};

/// Side-marker relabelling applied to names on a mirror: whole tokens (separated by
/// '_', '.', '-' or ' ') are swapped, case kept: by default r <-> l and right <-> left.
struct SideLabels {
  std::vector<std::pair<std::string, std::string>> pairs{{"r", "l"}, {"right", "left"}};
  /// @p name with every token of a pair replaced by its partner.
  std::string swap(const std::string& name) const;
  /// @p name's tokens that are no side label, joined by spaces: "tibia" of "tibia_r".
  std::string withoutSideTokens(const std::string& name) const;
  /// "right" or "left" when a token of @p name is a pair's first or second label ("tibia_r":
  /// "right"), else empty.
  std::string sideOf(const std::string& name) const;
  /// Parses "r:l,right:left". @throws InvalidArgumentError
  static SideLabels parse(std::string_view text);
};

struct ScalingOptions {
  /// Points on bones without a fit: left out (false; a warning lists and counts them), or
  /// kept in their atlas body's frame, marked so (true).
  bool keep_unmapped = false;
  /// Leave out the muscles with no point on a fitted bone (an atlas of both legs scaled
  /// onto one bone keeps only the muscles of that bone).
  bool only_fitted = false;
  /// mm, RMS: how far a subject's true attachment may lie from where the atlas's map puts
  /// it even under an exact map: the anatomical variation of attachments between people
  /// (docs/math.md). 0 unless the user sets it; combined in quadrature, and reported beside
  /// the map's error.
  double attachment_sd = 0.0;
  SideLabels side_labels;
};

/// A mapped point.
struct ScaledPoint {
  std::string role;
  std::string specimen_body;
  /// The body it lies on for the subject: relabelled when the bone's fit mirrors, and for
  /// an unmapped point when its muscle is relabelled (so that a row names one side).
  std::string subject_body;
  Eigen::Vector3d specimen = Eigen::Vector3d::Zero();
  Eigen::Vector3d subject = Eigen::Vector3d::Zero();  ///< mm; the specimen position when kept unmapped
  double predicted_tre = 0.0;  ///< mm; NaN when unmapped. FWM's TRE, FLE from the fit residual
  /// mm, RMS: the error of the map at this point (BoneMapping::mapError()). NaN when
  /// unmapped or when nothing is known of the map's error.
  double map_error = 0.0;
  std::string map_error_source;  ///< "surfaces" or "landmarks"
  bool error_extrapolated = false;  ///< the point lies beyond where the map's error is measured
  double attachment_sd = 0.0;  ///< mm: ScalingOptions::attachment_sd, the anatomical term
  /// mm, RMS: how far the true attachment may lie from the mapped one, the map's error and
  /// the anatomical term in quadrature. NaN when unmapped or map_error is.
  double predicted_error = 0.0;
  bool mapped = false;
  bool omitted = false;  ///< unmapped and left out (not ScalingOptions::keep_unmapped)

  /// The frame its coordinates are in: "subject", "atlas <specimen body>" when kept
  /// unmapped, or "omitted".
  std::string frame() const;
};

struct ScaledMuscle {
  std::string specimen_name;
  std::string subject_name;  ///< relabelled when all its bones mirror
  std::vector<ScaledPoint> points;
  std::vector<std::string> extra_values;
  bool mapped = true;  ///< every point mapped
  /// Origin-to-insertion distance, mm, when both lie on the same bone. Across a joint the
  /// distance depends on the posture, which bone-local atlas coordinates do not fix: NaN.
  double specimen_length = 0.0;
  double subject_length = 0.0;
};

struct ScaledAtlas {
  AtlasTable atlas;  ///< the input, for its columns
  std::vector<ScaledMuscle> muscles;
  std::vector<Warning> warnings;  ///< what may be wrong, and what to do
  std::vector<std::string> notes;     ///< what was done as asked that a user should know (points kept unmapped)
};

/// Maps every point of @p atlas with the mapping of its bone. Points on bones without a
/// mapping are left out or kept (ScalingOptions::keep_unmapped); a warning (left out) or a
/// note (kept) lists those bones and counts their points and muscles.
ScaledAtlas scaleAtlas(const AtlasTable& atlas, const std::map<std::string, BoneMapping>& bones,
                       const ScalingOptions& options = {});

}  // namespace osteoscale
