#pragma once
// Reading a rendered window back and writing it as PNG, atomically.

#include <filesystem>

class vtkRenderWindow;

namespace osteoscale::render_detail {

/// Reads @p window's pixels (back buffer) and writes them to @p png atomically.
void writeWindowPng(vtkRenderWindow* window, const std::filesystem::path& png);

}  // namespace osteoscale::render_detail
