#pragma once
// The one platform-specific seam of the render module: an OSMesa context that VTK
// renders into with no X server (see osmesa_context.cpp for why and how).

#include <cstdint>
#include <vector>

class vtkGenericOpenGLRenderWindow;

namespace osteoscale::render_detail {

/// An OSMesa OpenGL 3.2 core context, current on its own RGBA buffer for its lifetime,
/// and a VTK render window bound to it.
class OffscreenContext {
 public:
  OffscreenContext(int width, int height);
  ~OffscreenContext();
  OffscreenContext(const OffscreenContext&) = delete;
  OffscreenContext& operator=(const OffscreenContext&) = delete;

  /// The VTK window to add renderers to; owned by this context.
  vtkGenericOpenGLRenderWindow* window() const { return window_; }

 private:
  void* context_ = nullptr;  // OSMesaContext
  std::vector<std::uint8_t> buffer_;
  vtkGenericOpenGLRenderWindow* window_ = nullptr;
};

}  // namespace osteoscale::render_detail
