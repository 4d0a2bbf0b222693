#pragma once
/// @file landmarks.h
/// Named landmark sets, the landmark CSV format, and matching a source set to a
/// target set by name. Coordinates are held in millimetres; each set remembers the
/// unit its file was written in.

#include "osteoscale/core/units.h"
#include "osteoscale/core/warning.h"

#include <Eigen/Core>

#include <filesystem>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace osteoscale {

/// One named bony landmark.
struct Landmark {
  std::string name;          ///< Unique within its set; the key for matching.
  Eigen::Vector3d position;  ///< Millimetres.
  double weight = 1.0;       ///< w_i >= 0; 0 marks the landmark as missing.
  /// Columns of the file beyond name, x, y, z and weight, kept so a round trip loses nothing.
  std::vector<std::pair<std::string, std::string>> extra;
};

/// A named set of landmarks, in file order.
struct LandmarkSet {
  std::string origin;                              ///< Where it came from (a path), for messages.
  LengthUnit file_unit = LengthUnit::Millimetre;   ///< The unit of the file it was read from.
  std::vector<Landmark> landmarks;

  /// The landmark called @p name, or nullptr.
  const Landmark* find(std::string_view name) const;
};

/// Parses landmark CSV text: a header `name,x,y,z[,weight]` (any order, further
/// columns kept), `#` comment lines, blank lines, RFC 4180 quoting, CRLF line ends
/// and a UTF-8 byte-order mark are accepted. A landmark with weight 0 (missing) may
/// leave its coordinates empty; they are then NaN.
/// The file may state its unit in a comment line before the first landmark,
/// `# unit: m` (mm, cm or m); otherwise @p declared_unit applies, and mm by default.
/// @param origin         names the text in error messages (usually the file path).
/// @param declared_unit  the unit the caller says the file is in; coordinates are
///                       converted to mm. A file that states another unit is an error.
/// @throws ParseError naming origin and line for a missing header or column, a wrong
///         field count, a non-numeric or non-finite value, a negative weight, an empty
///         or duplicate name, an unknown or conflicting unit.
LandmarkSet parseLandmarksCsv(std::string_view text, const std::string& origin,
                              std::optional<LengthUnit> declared_unit = std::nullopt);

/// Reads a landmark CSV file; see parseLandmarksCsv().
/// @throws IoError when the file cannot be read; ParseError when it is malformed.
LandmarkSet readLandmarksCsv(const std::filesystem::path& path,
                             std::optional<LengthUnit> declared_unit = std::nullopt);

/// Formats @p set as landmark CSV in @p unit, with a comment line stating the unit.
/// Numbers are written with 17 significant digits, so that parsing them back is exact.
std::string formatLandmarksCsv(const LandmarkSet& set, LengthUnit unit = LengthUnit::Millimetre);

/// Writes formatLandmarksCsv() to @p path atomically.
void writeLandmarksCsv(const std::filesystem::path& path, const LandmarkSet& set,
                       LengthUnit unit = LengthUnit::Millimetre);

/// The landmark file formats osteoscale reads and writes.
enum class LandmarkFormat {
  Csv,         ///< `name,x,y,z[,weight]`, osteoscale's own
  SlicerJson,  ///< 3D Slicer markups `.mrk.json`
  SlicerFcsv,  ///< legacy 3D Slicer `.fcsv` (Slicer 4.x to 5.x)
  MeshLabPp,   ///< MeshLab picked points `.pp` (XML)
};

/// The format named by a file's extension: .csv, .mrk.json (or .json), .fcsv, .pp.
/// @throws InvalidArgumentError for any other extension, listing the known ones.
LandmarkFormat landmarkFormatFromPath(const std::filesystem::path& path);

/// Parses "csv", "mrk.json" (or "slicer"), "fcsv", "pp" (or "meshlab").
/// @throws InvalidArgumentError
LandmarkFormat parseLandmarkFormat(std::string_view text);
std::string_view landmarkFormatName(LandmarkFormat format) noexcept;

/// Reads a landmark file of any supported format.
///
/// Units: Slicer files state theirs (`coordinateUnits`; .fcsv is always mm), CSV may
/// (`# unit: m`); otherwise @p declared_unit applies, and mm by default. A declared unit
/// that contradicts the file is an error.
///
/// Coordinate systems: Slicer files may be in RAS or LPS; both are converted to LPS (the
/// frame Slicer writes models and markups in since 4.11), so that landmarks and models
/// saved by Slicer agree. CSV and MeshLab files are taken as they are (the mesh's frame).
///
/// Missing landmarks (Slicer `positionStatus` missing or undefined, MeshLab `active="0"`)
/// are kept with weight 0, never dropped.
/// @param format  std::nullopt: from the extension.
/// @throws IoError, ParseError (naming file and line where the format has lines, or
///         the control point), InvalidArgumentError for an unknown extension
LandmarkSet readLandmarks(const std::filesystem::path& path, std::optional<LandmarkFormat> format = std::nullopt,
                          std::optional<LengthUnit> declared_unit = std::nullopt);

/// Formats @p set in @p format and @p unit. Weights other than 0 and 1 survive only in
/// CSV; Slicer and MeshLab files mark weight 0 as missing / inactive.
std::string formatLandmarks(const LandmarkSet& set, LandmarkFormat format, LengthUnit unit = LengthUnit::Millimetre);

/// Writes formatLandmarks() atomically; the format follows the extension unless given.
void writeLandmarks(const std::filesystem::path& path, const LandmarkSet& set,
                    std::optional<LandmarkFormat> format = std::nullopt, LengthUnit unit = LengthUnit::Millimetre);

/// Parsers of the individual formats, for text already in memory; @p origin names it in errors.
LandmarkSet parseSlicerJson(std::string_view text, const std::string& origin,
                            std::optional<LengthUnit> declared_unit = std::nullopt);
LandmarkSet parseSlicerFcsv(std::string_view text, const std::string& origin,
                            std::optional<LengthUnit> declared_unit = std::nullopt);
LandmarkSet parseMeshLabPp(std::string_view text, const std::string& origin,
                           std::optional<LengthUnit> declared_unit = std::nullopt);
std::string formatSlicerJson(const LandmarkSet& set, LengthUnit unit = LengthUnit::Millimetre);
std::string formatSlicerFcsv(const LandmarkSet& set);
std::string formatMeshLabPp(const LandmarkSet& set, LengthUnit unit = LengthUnit::Millimetre);

/// False when the landmark's file says it is not a surface point (an `on_surface` column
/// holding "no", as derived centres have): such landmarks are not checked against the mesh.
bool expectedOnSurface(const Landmark& landmark);

/// @p set with isotropic Gaussian noise of standard deviation @p sigma (mm, per axis)
/// added to every landmark that has a position; the same @p seed gives the same noise.
/// For known-truth studies and simulations.
LandmarkSet addNoise(const LandmarkSet& set, double sigma, std::uint64_t seed);

/// A set from arrays (the Python module's): @p names and @p positions (mm) in order, and
/// the weights (empty: all 1). The checks of a file's: each name present, printable and
/// used once; every coordinate finite; every weight finite and >= 0. Messages name
/// @p origin as a file would be named, with the landmark's index as its line.
/// @throws ParseError, InvalidArgumentError (mismatched lengths)
LandmarkSet landmarksFromArrays(const std::vector<std::string>& names, const Eigen::Matrix3Xd& positions,
                                const std::vector<double>& weights, const std::string& origin);

/// Landmarks present in both sets, paired by name, as 3 x N matrices (the layout of
/// Eigen::umeyama). Column i of source and target is landmark names[i].
struct LandmarkPairs {
  std::vector<std::string> names;
  Eigen::Matrix3Xd source;  ///< mm
  Eigen::Matrix3Xd target;  ///< mm
  /// The product of the landmark's weights in the two files (1 where a file has none).
  Eigen::VectorXd weights;
  std::vector<std::string> source_only;  ///< Names in the source set only, left out.
  std::vector<std::string> target_only;  ///< Names in the target set only, left out.
  /// Suspicious but legal: the two sides' extents differ by more than 3x (a unit
  /// mix-up, most likely; the sentence names the pair and the fix).
  std::vector<Warning> warnings;
};

/// Pairs @p source and @p target landmarks by name, in source order.
/// @throws InvalidArgumentError when fewer than 3 names are common to both sets; the
///         message lists the names found on one side only.
LandmarkPairs matchLandmarks(const LandmarkSet& source, const LandmarkSet& target);

/// One landmark file as readLandmarks() takes it.
struct LandmarkFile {
  std::filesystem::path path;
  std::optional<LandmarkFormat> format;  ///< std::nullopt: from the extension
  std::optional<LengthUnit> declared_unit;
};

/// matchLandmarks() of the two files, read at once on two threads: a table of 10^6 rows
/// is 40 MB to parse (docs/performance.md). Where both files fail, the source's error is
/// the one thrown. @throws as readLandmarks() and matchLandmarks()
LandmarkPairs readLandmarkPairs(const LandmarkFile& source, const LandmarkFile& target);

}  // namespace osteoscale
