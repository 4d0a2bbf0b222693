#pragma once
// Command-line options shared by the subcommands: the fit mode, reflection handling,
// units and formats. Parsing only; the meaning lives in the library.

#include "osteoscale/fit/fit.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/core/units.h"

#include <CLI/CLI.hpp>

#include <optional>
#include <string>

namespace osteoscale::cli {

struct FitArguments {
  bool rigid = false;
  std::string reflection = "forbid";
  std::string mirror_plane;  // empty: not given
  std::string units;         // both files
  std::string source_units;
  std::string target_units;
  std::string format;  // both files; empty: from the extension
  std::string source_format;
  std::string target_format;

  FitOptions toOptions() const;
  std::optional<LengthUnit> sourceUnit() const;
  std::optional<LengthUnit> targetUnit() const;
};

/// A check for numeric options: a finite number >= @p minimum (> it unless
/// @p minimum_allowed). NaN and infinities are refused, which CLI11's range checks let
/// through (every comparison with NaN is false).
CLI::Validator finiteNumber(double minimum, bool minimum_allowed = true);

/// The unit an option names, or nothing when it was not given (empty).
/// @throws InvalidArgumentError for an unknown unit
std::optional<LengthUnit> optionalUnit(const std::string& text);
/// The landmark format an option names, or nothing when it was not given (empty).
std::optional<LandmarkFormat> optionalFormat(const std::string& text);

/// Reads both landmark files with the declared formats and units and pairs them by name.
LandmarkPairs loadLandmarkPairs(const std::string& source, const std::string& target, const FitArguments& arguments);

/// Adds --rigid, --reflection, --mirror-plane and the unit options to @p command.
void addFitOptions(CLI::App& command, FitArguments& arguments);

}  // namespace osteoscale::cli
