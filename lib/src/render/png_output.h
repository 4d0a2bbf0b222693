#pragma once
// Reading a rendered window back and writing it as PNG, atomically.

#include <filesystem>
#include <string>

class vtkRenderWindow;

namespace osteoscale::render_detail {

/// @p rgb (@p width x @p height pixels, 3 bytes each, rows from the bottom, as OpenGL reads
/// them back) as PNG bytes, with libpng. @throws Error when libpng fails
std::string encodePng(const unsigned char* rgb, int width, int height);

/// The window's image (its back buffer, read as drawn) as PNG bytes.
/// @throws Error when it cannot be read back or encoded
std::string encodeWindowPng(vtkRenderWindow* window);

/// encodeWindowPng(), written atomically to @p png.
void writeWindowPng(vtkRenderWindow* window, const std::filesystem::path& png);

}  // namespace osteoscale::render_detail
