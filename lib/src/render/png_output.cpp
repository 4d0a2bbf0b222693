#include "png_output.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/render/render.h"

#include <fmt/format.h>
#include <png.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>

#include <csetjmp>
#include <exception>
#include <vector>

namespace osteoscale {

namespace render_detail {

namespace {

/// libpng's error handler: keeps the message and returns to encodePng's setjmp, as libpng
/// requires of a handler (it must not return to libpng).
struct PngErrors {
  std::string message;
  static void error(png_structp png, png_const_charp message) {
    static_cast<PngErrors*>(png_get_error_ptr(png))->message = message;
    png_longjmp(png, 1);
  }
  static void warning(png_structp, png_const_charp) {}
};

/// The write and info structs of one encoding, freed however it ends.
class PngWriteStructs {
 public:
  explicit PngWriteStructs(PngErrors* errors)
      : png_(png_create_write_struct(PNG_LIBPNG_VER_STRING, errors, &PngErrors::error, &PngErrors::warning)),
        info_(png_ != nullptr ? png_create_info_struct(png_) : nullptr) {
    if (png_ == nullptr || info_ == nullptr) throw Error("cannot encode the image as PNG: libpng is out of memory");
  }
  ~PngWriteStructs() { png_destroy_write_struct(&png_, &info_); }
  PngWriteStructs(const PngWriteStructs&) = delete;
  PngWriteStructs& operator=(const PngWriteStructs&) = delete;
  png_structp png() const { return png_; }
  png_infop info() const { return info_; }

 private:
  png_structp png_;
  png_infop info_;
};

void appendToString(png_structp png, png_bytep data, png_size_t length) {
  static_cast<std::string*>(png_get_io_ptr(png))->append(reinterpret_cast<const char*>(data), length);
}

void flushNothing(png_structp) {}

}  // namespace

std::string encodePng(const unsigned char* rgb, int width, int height) {
  // Rows as read back from OpenGL: the bottom one first.
  std::vector<png_bytep> rows(static_cast<std::size_t>(height));
  const std::size_t stride = 3 * static_cast<std::size_t>(width);
  for (int r = 0; r < height; ++r) {
    rows[static_cast<std::size_t>(r)] = const_cast<png_bytep>(rgb + stride * static_cast<std::size_t>(height - 1 - r));
  }
  std::string bytes;
  bytes.reserve(stride * static_cast<std::size_t>(height) / 8);
  PngErrors errors;
  const PngWriteStructs structs(&errors);
  png_structp png = structs.png();
  // Nothing between here and libpng's longjmp owns a resource: the strings, the rows and
  // the structs are all made before it.
  if (setjmp(png_jmpbuf(png)) != 0) throw Error(fmt::format("cannot encode the image as PNG: {}", errors.message));
  png_set_write_fn(png, &bytes, &appendToString, &flushNothing);
  png_set_IHDR(png, structs.info(), static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  // One filter, Up, at zlib level 3 (docs/rendering.md, "What a study's images cost"):
  // libpng's default tries all five filters on every row and keeps the best, which was
  // half of encoding an image (through vtkPNGWriter, which offers no choice of filter). Up
  // alone at level 3 is faster, for smaller files on these images: flat backgrounds and
  // smooth shading repeat the row above.
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_UP);
  png_set_compression_level(png, 3);
  png_write_info(png, structs.info());
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  return bytes;
}

}  // namespace render_detail

ImageWriter::~ImageWriter() {
  // A failure that wait() did not report is dropped here: the caller is already leaving
  // by another error, or chose not to wait. wait() waits for every write before it throws.
  try {
    wait();
  } catch (...) {
  }
}

void ImageWriter::write(const std::filesystem::path& png, std::vector<std::uint8_t> rgb, int width, int height) {
  pending_.push_back(std::async(std::launch::async, [png, pixels = std::move(rgb), width, height] {
    writeFileAtomically(png, render_detail::encodePng(pixels.data(), width, height));
  }));
}

void ImageWriter::wait() {
  std::exception_ptr first;
  for (std::future<void>& write : pending_) {
    try {
      write.get();
    } catch (...) {
      if (!first) first = std::current_exception();
    }
  }
  pending_.clear();
  if (first) std::rethrow_exception(first);
}

Rgb RgbImage::at(int column, int row) const {
  const std::size_t i = (static_cast<std::size_t>(row) * static_cast<std::size_t>(width) + static_cast<std::size_t>(column)) * 3;
  return {pixels[i] / 255.0, pixels[i + 1] / 255.0, pixels[i + 2] / 255.0};
}

RgbImage readPng(const std::filesystem::path& png) {
  vtkNew<vtkPNGReader> reader;
  if (reader->CanReadFile(png.c_str()) == 0) throw IoError(fmt::format("cannot read '{}' as PNG", png.string()));
  reader->SetFileName(png.c_str());
  reader->Update();
  vtkImageData* image = reader->GetOutput();
  int dims[3];
  image->GetDimensions(dims);
  const int components = image->GetNumberOfScalarComponents();
  RgbImage out;
  out.width = dims[0];
  out.height = dims[1];
  out.pixels.resize(static_cast<std::size_t>(dims[0]) * static_cast<std::size_t>(dims[1]) * 3);
  for (int row = 0; row < dims[1]; ++row) {
    for (int column = 0; column < dims[0]; ++column) {
      // VTK's image rows run from the bottom.
      const auto* source = static_cast<const unsigned char*>(image->GetScalarPointer(column, dims[1] - 1 - row, 0));
      for (int c = 0; c < 3; ++c) {
        out.pixels[(static_cast<std::size_t>(row) * static_cast<std::size_t>(dims[0]) + static_cast<std::size_t>(column)) * 3 +
                   static_cast<std::size_t>(c)] = source[std::min(c, components - 1)];
      }
    }
  }
  return out;
}

}  // namespace osteoscale
