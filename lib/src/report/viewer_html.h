#pragma once
// The HTML of the report's interactive 3D view (private to the report module;
// docs/report-viewer.md).

#include "osteoscale/report/study_report.h"

#include <string>

namespace osteoscale::report_detail {

/// The viewer script: viewer.js bundled with three.js (generated at build time from
/// lib/src/report/viewer/viewer.js and third_party/three by cmake/embed_text.cmake).
const std::string& viewerScript();

/// RFC 4648 base64, for embedding PNG and glTF data in the page.
std::string base64(const std::string& bytes);

/// The container of one bone's view, with its scene as JSON; viewerScript() draws it.
std::string viewerContainer(const BoneViewer& viewer, const std::string& title);

}  // namespace osteoscale::report_detail
