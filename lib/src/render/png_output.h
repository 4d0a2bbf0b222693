#pragma once
// Encoding a rendered image as PNG (SharedWindow::png reads it back).

#include <string>

namespace osteoscale::render_detail {

/// @p rgb (@p width x @p height pixels, 3 bytes each, rows from the bottom, as OpenGL reads
/// them back) as PNG bytes, with libpng. @throws Error when libpng fails
std::string encodePng(const unsigned char* rgb, int width, int height);

}  // namespace osteoscale::render_detail
