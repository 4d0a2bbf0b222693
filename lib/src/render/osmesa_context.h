#pragma once
// The one platform-specific seam of the render module: an OSMesa context that VTK
// renders into with no X server (see osmesa_context.cpp for why and how).

#include <array>
#include <filesystem>
#include <cstdint>
#include <string>
#include <vector>

class vtkGenericOpenGLRenderWindow;

namespace osteoscale {
class ImageWriter;
}

namespace osteoscale::render_detail {

/// An OSMesa OpenGL 3.2 core context, current on a small RGBA buffer of its own for its
/// lifetime, and a VTK render window bound to it, which draws into VTK's framebuffers.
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
  // OSMesa's own buffer, which a context needs to be current: a small one, since VTK draws
  // into framebuffers of its own (docs/rendering.md, "What a study's images cost").
  static constexpr int kBufferSide = 16;
  void* context_ = nullptr;  // OSMesaContext
  std::vector<std::uint8_t> buffer_ = std::vector<std::uint8_t>(4 * kBufferSide * kBufferSide);
  vtkGenericOpenGLRenderWindow* window_ = nullptr;
};

/// This thread's context, made once and kept for the next image, made current with its
/// window at least @p width x @p height: a new context compiles every shader again (llvmpipe
/// JITs each), so scenes and charts of every size share one. The window only grows (a
/// resize reallocates VTK's framebuffers; docs/rendering.md), and an image smaller than
/// it is drawn in its lower left corner (SharedWindow).
OffscreenContext& sharedContext(int width, int height);

/// One image's use of the shared context's window (sharedContext()), drawn in the window's
/// lower left @p width x @p height pixels: its renderers take their viewports from
/// viewport(), and the renderers it adds are dropped at the end, while the window, its
/// context and its compiled shaders are kept for the next image.
class SharedWindow {
 public:
  /// @param samples  multisamples a pixel: 0, the scenes' and bar charts' (docs/rendering.md),
  ///                 or more for an image of sloping lines, whose edges they smooth
  SharedWindow(int width, int height, int samples = 0);
  ~SharedWindow();
  SharedWindow(const SharedWindow&) = delete;
  SharedWindow& operator=(const SharedWindow&) = delete;
  vtkGenericOpenGLRenderWindow* get() const { return window_; }

  /// The rectangle @p x0 to @p x1 and @p y0 to @p y1, in fractions of the image from its
  /// lower left corner, in fractions of the window, as vtkViewport::SetViewport takes it.
  std::array<double, 4> viewport(double x0, double y0, double x1, double y1) const;

  /// The drawn image (the back buffer's lower left width x height, read as drawn): RGB,
  /// rows from the bottom. @throws Error when it cannot be read back
  std::vector<std::uint8_t> pixels() const;

  /// pixels() as PNG. @throws Error when they cannot be read back or encoded
  std::string png() const;

  /// pixels() written to @p png atomically: by @p writer, on another thread, or here when
  /// it is null. @throws Error, IoError
  void writePng(const std::filesystem::path& png, ImageWriter* writer) const;

 private:
  vtkGenericOpenGLRenderWindow* window_;
  int width_, height_;
};

}  // namespace osteoscale::render_detail
