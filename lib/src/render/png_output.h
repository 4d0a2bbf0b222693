#pragma once
// Reading a rendered window back and writing it as PNG, atomically.

#include <filesystem>
#include <string>

class vtkRenderWindow;

namespace osteoscale::render_detail {

/// Reads @p window's pixels (back buffer) and writes them to @p png atomically.
/// The window's image as PNG bytes. @throws Error when VTK cannot encode it
std::string encodeWindowPng(vtkRenderWindow* window);

/// encodeWindowPng(), written atomically to @p png.
void writeWindowPng(vtkRenderWindow* window, const std::filesystem::path& png);

}  // namespace osteoscale::render_detail
