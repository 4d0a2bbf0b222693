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
  friend OffscreenContext& sharedContext(int width, int height);
  void* context_ = nullptr;  // OSMesaContext
  std::vector<std::uint8_t> buffer_;
  vtkGenericOpenGLRenderWindow* window_ = nullptr;
};

/// This thread's context, made once and kept for the next scene, made current at @p width
/// x @p height: a new context compiles every shader again (llvmpipe JITs each), so scenes
/// and charts of every size share one.
OffscreenContext& sharedContext(int width, int height);

/// One scene's use of the shared context's window (sharedContext()): the renderers it
/// adds are dropped at the end of the scene, and the window, its context and its compiled
/// shaders are kept for the next.
class SharedWindow {
 public:
  SharedWindow(int width, int height);
  ~SharedWindow();
  SharedWindow(const SharedWindow&) = delete;
  SharedWindow& operator=(const SharedWindow&) = delete;
  vtkGenericOpenGLRenderWindow* get() const { return window_; }

 private:
  vtkGenericOpenGLRenderWindow* window_;
};

}  // namespace osteoscale::render_detail
