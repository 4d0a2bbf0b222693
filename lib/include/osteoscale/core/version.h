#pragma once
/// @file version.h
/// The one version string that every JSON output, run.json, the report's footer and
/// `osteoscale --version` give: the project version, and where the source was a git
/// work tree at configure time, its `git describe` (e.g. "0.1.0 (git 5871afc)").

#include <string>

namespace osteoscale {

std::string version();

}  // namespace osteoscale
