#include "fit_options.h"

#include <cmath>

#include <fmt/format.h>

#include "osteoscale/core/error.h"

namespace osteoscale::cli {

void addFitOptions(CLI::App& command, FitArguments& arguments) {
  command.add_flag("--rigid", arguments.rigid, "Fit a rigid transform (s = 1) instead of a similarity");
  command.add_option("--reflection", arguments.reflection,
                     "forbid: det R = +1 (eq. 24 correction); allow: a mirror when it fits better; force: reflect "
                     "the source across --mirror-plane, then fit a rotation")
      ->check(CLI::IsMember({"forbid", "allow", "force"}, CLI::ignore_case))
      ->default_str("forbid");
  command.add_option("--mirror-plane", arguments.mirror_plane,
                     "x, y or z: the source coordinate negated by --reflection force (default x)")
      ->check(CLI::IsMember({"x", "y", "z"}, CLI::ignore_case));
  command.add_option("--units", arguments.units, "Unit of both landmark files when they do not say: mm, cm or m");
  command.add_option("--source-units", arguments.source_units, "Unit of the source landmark file")
      ->excludes("--units");
  command.add_option("--target-units", arguments.target_units, "Unit of the target landmark file")
      ->excludes("--units");
  const auto formats = CLI::IsMember({"csv", "mrk.json", "fcsv", "pp"}, CLI::ignore_case);
  command.add_option("--format", arguments.format, "Format of both landmark files (default: from the extension)")
      ->check(formats);
  command.add_option("--source-format", arguments.source_format, "Format of the source landmark file")
      ->check(formats)
      ->excludes("--format");
  command.add_option("--target-format", arguments.target_format, "Format of the target landmark file")
      ->check(formats)
      ->excludes("--format");
}

FitOptions FitArguments::toOptions() const {
  FitOptions options;
  options.mode = rigid ? FitMode::Rigid : FitMode::Similarity;
  options.reflection = parseReflectionMode(reflection);
  if (!mirror_plane.empty()) {
    if (options.reflection == ReflectionMode::Forbid) {
      throw InvalidArgumentError("--mirror-plane needs --reflection force or allow");
    }
    options.mirror_plane = parseMirrorPlane(mirror_plane);
  }
  return options;
}

CLI::Validator finiteNumber(double minimum, bool minimum_allowed) {
  const std::string rule = fmt::format("a finite number {} {:g}", minimum_allowed ? ">=" : ">", minimum);
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        double value = 0.0;
        if (!CLI::detail::lexical_cast(text, value) || !std::isfinite(value) ||
            !(minimum_allowed ? value >= minimum : value > minimum)) {
          return "'" + text + "' is not " + rule;
        }
        return {};
      },
      "NUMBER");
}

std::optional<LengthUnit> optionalUnit(const std::string& text) {
  return text.empty() ? std::nullopt : std::optional<LengthUnit>(parseLengthUnit(text));
}

std::optional<LandmarkFormat> optionalFormat(const std::string& text) {
  return text.empty() ? std::nullopt : std::optional<LandmarkFormat>(parseLandmarkFormat(text));
}

namespace {
/// The option for one file, else the one for both.
const std::string& either(const std::string& specific, const std::string& both) {
  return specific.empty() ? both : specific;
}
}  // namespace

LandmarkPairs loadLandmarkPairs(const std::string& source, const std::string& target, const FitArguments& arguments) {
  return readLandmarkPairs(
      {source, optionalFormat(either(arguments.source_format, arguments.format)), arguments.sourceUnit()},
      {target, optionalFormat(either(arguments.target_format, arguments.format)), arguments.targetUnit()});
}

std::optional<LengthUnit> FitArguments::sourceUnit() const { return optionalUnit(either(source_units, units)); }
std::optional<LengthUnit> FitArguments::targetUnit() const { return optionalUnit(either(target_units, units)); }

}  // namespace osteoscale::cli
