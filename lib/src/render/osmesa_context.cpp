// Off-screen OpenGL for VTK through OSMesa, with no X server and DISPLAY unset.
//
// Debian 12's VTK 9.1 is built for X11 only: it has no vtkOSOpenGLRenderWindow, and a
// plain vtkRenderWindow wants a display. What works (docs/rendering.md):
// create an OSMesa core-profile context ourselves, make it current on a buffer, and
// hand it to a vtkGenericOpenGLRenderWindow that does not own its context.
//
// The catch is GLEW 2.2, which VTK uses: it loads every GL entry point through
// glXGetProcAddressARB, and glewInit asks glXGetCurrentDisplay, glXQueryVersion and
// glXGetClientString. Without a GLX context those fail ("GLEW could not be
// initialized: Missing GL version") and VTK then crashes. This file therefore defines
// those few GLX functions itself, answered from OSMesa: the executable exports them,
// so the dynamic linker binds GLEW's calls here rather than to libGLX. OSMesa is linked
// ahead of VTK so that VTK's direct gl* calls bind to it as well.

#include "osmesa_context.h"

#include "png_output.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/render/render.h"

#include <GL/osmesa.h>
#include <fmt/format.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkRendererCollection.h>
#include <vtkNew.h>
#include <vtkUnsignedCharArray.h>

#include <algorithm>

#include <cstring>
#include <memory>

extern "C" {

using OsteoscaleGlxFunction = void (*)();

// A non-null stand-in for the X Display; GLEW only checks that there is one.
__attribute__((visibility("default"))) void* glXGetCurrentDisplay() {
  static int dummy_display = 0;
  return &dummy_display;
}

__attribute__((visibility("default"))) int glXQueryVersion(void*, int* major, int* minor) {
  if (major != nullptr) *major = 1;
  if (minor != nullptr) *minor = 4;
  return 1;
}

// No GLX extensions: GLEW then initialises only the core GL entry points.
__attribute__((visibility("default"))) const char* glXGetClientString(void*, int) { return ""; }

__attribute__((visibility("default"))) OsteoscaleGlxFunction glXGetProcAddressARB(const unsigned char* name) {
  const char* text = reinterpret_cast<const char*>(name);
  if (std::strcmp(text, "glXGetCurrentDisplay") == 0) {
    return reinterpret_cast<OsteoscaleGlxFunction>(&glXGetCurrentDisplay);
  }
  if (std::strcmp(text, "glXQueryVersion") == 0) return reinterpret_cast<OsteoscaleGlxFunction>(&glXQueryVersion);
  if (std::strcmp(text, "glXGetClientString") == 0) {
    return reinterpret_cast<OsteoscaleGlxFunction>(&glXGetClientString);
  }
  return reinterpret_cast<OsteoscaleGlxFunction>(OSMesaGetProcAddress(text));
}

__attribute__((visibility("default"))) OsteoscaleGlxFunction glXGetProcAddress(const unsigned char* name) {
  return glXGetProcAddressARB(name);
}

}  // extern "C"

namespace osteoscale::render_detail {

namespace {

void checkImageSize(int width, int height) {
  if (width < 16 || height < 16 || width > 8192 || height > 8192) {
    throw InvalidArgumentError(fmt::format("image size {} x {} is outside 16..8192 pixels", width, height));
  }
}

}  // namespace

OffscreenContext::OffscreenContext(int width, int height) {
  checkImageSize(width, height);
  const int attributes[] = {OSMESA_FORMAT,
                            OSMESA_RGBA,
                            OSMESA_DEPTH_BITS,
                            0,
                            OSMESA_STENCIL_BITS,
                            0,
                            OSMESA_ACCUM_BITS,
                            0,
                            OSMESA_PROFILE,
                            OSMESA_CORE_PROFILE,
                            OSMESA_CONTEXT_MAJOR_VERSION,
                            3,
                            OSMESA_CONTEXT_MINOR_VERSION,
                            2,
                            0};
  OSMesaContext context = OSMesaCreateContextAttribs(attributes, nullptr);
  if (context == nullptr) throw Error("cannot create an OSMesa OpenGL 3.2 core context for off-screen rendering");
  context_ = context;
  if (OSMesaMakeCurrent(context, buffer_.data(), GL_UNSIGNED_BYTE, kBufferSide, kBufferSide) == 0) {
    OSMesaDestroyContext(context);
    throw Error("cannot make the OSMesa context current");
  }
  window_ = vtkGenericOpenGLRenderWindow::New();
  window_->SetOwnContext(false);
  window_->SetReadyForRendering(true);
  window_->SetIsCurrent(true);
  window_->SetOffScreenRendering(1);
  window_->SetSize(width, height);
  // No multisampling unless an image asks for it (SharedWindow), from the first image on:
  // VTK's default of 8 samples had made the window's first image (a study's first chart)
  // differ from the same chart drawn after a scene, and llvmpipe resolves samples with a
  // blit shader that it compiles anew in every process, a cost on a study's first image
  // (docs/rendering.md measures it).
  window_->SetMultiSamples(0);
  window_->SetAlphaBitPlanes(1);
  // VTK draws into framebuffers of its own, the window's size, and the image is read from
  // them: nothing needs the copy to OSMesa's buffer that VTK makes after each image.
  window_->SetFrameBlitModeToNoBlit();
}

OffscreenContext::~OffscreenContext() {
  if (window_ != nullptr) {
    window_->Finalize();
    window_->Delete();
  }
  if (context_ != nullptr) OSMesaDestroyContext(static_cast<OSMesaContext>(context_));
}

OffscreenContext& sharedContext(int width, int height) {
  // One context a thread, for every image size (a study draws its scenes at 1600 x 900 and
  // its charts at 1600 x 600), whose window grows to the largest image asked for.
  checkImageSize(width, height);
  thread_local std::unique_ptr<OffscreenContext> context;
  if (!context) context = std::make_unique<OffscreenContext>(width, height);
  if (OSMesaMakeCurrent(static_cast<OSMesaContext>(context->context_), context->buffer_.data(), GL_UNSIGNED_BYTE,
                        OffscreenContext::kBufferSide, OffscreenContext::kBufferSide) == 0) {
    throw Error("cannot make the OSMesa context current again");
  }
  const int* size = context->window_->GetSize();
  const int window_width = std::max(size[0], width), window_height = std::max(size[1], height);
  if (size[0] != window_width || size[1] != window_height) context->window_->SetSize(window_width, window_height);
  return *context;
}

SharedWindow::SharedWindow(int width, int height, int samples)
    : window_(sharedContext(width, height).window()), width_(width), height_(height) {
  // Set for every image, so that none depends on what the window drew before.
  window_->SetMultiSamples(samples);
}

SharedWindow::~SharedWindow() {
  vtkRendererCollection* renderers = window_->GetRenderers();
  while (renderers->GetNumberOfItems() > 0) window_->RemoveRenderer(static_cast<vtkRenderer*>(renderers->GetItemAsObject(0)));
}

std::array<double, 4> SharedWindow::viewport(double x0, double y0, double x1, double y1) const {
  const int* size = window_->GetSize();
  const double across = static_cast<double>(width_) / size[0], up = static_cast<double>(height_) / size[1];
  return {x0 * across, y0 * up, x1 * across, y1 * up};
}

std::vector<std::uint8_t> SharedWindow::pixels() const {
  std::vector<std::uint8_t> rgb(3 * static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_));
  // VTK reads into an array of the right size as it is: here, one over rgb's memory.
  vtkNew<vtkUnsignedCharArray> view;
  view->SetNumberOfComponents(3);
  view->SetArray(rgb.data(), static_cast<vtkIdType>(rgb.size()), /*save=*/1);
  if (window_->GetPixelData(0, 0, width_ - 1, height_ - 1, /*front=*/0, view, /*right=*/0) != VTK_OK ||
      view->GetPointer(0) != rgb.data()) {
    throw Error(fmt::format("cannot read the {} x {} image back from the OpenGL context", width_, height_));
  }
  return rgb;
}

std::string SharedWindow::png() const { return encodePng(pixels().data(), width_, height_); }

void SharedWindow::writePng(const std::filesystem::path& png, ImageWriter* writer) const {
  if (writer != nullptr) {
    writer->write(png, pixels(), width_, height_);
  } else {
    writeFileAtomically(png, this->png());
  }
}

}  // namespace osteoscale::render_detail
