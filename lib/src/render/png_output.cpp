#include "png_output.h"

#include "osteoscale/atomic_file.h"
#include "osteoscale/error.h"
#include "osteoscale/render.h"

#include <fmt/format.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>
#include <vtkPNGWriter.h>
#include <vtkRenderWindow.h>
#include <vtkUnsignedCharArray.h>
#include <vtkWindowToImageFilter.h>

#include <string_view>

namespace osteoscale {

namespace render_detail {

std::string encodeWindowPng(vtkRenderWindow* window) {
  vtkNew<vtkWindowToImageFilter> grab;
  grab->SetInput(window);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  // The window has just been drawn: read it as it is. By default the filter draws it
  // again first, which took 0.06-0.08 s of an image's 0.3 s at 1600 x 900 here, for the
  // same pixels.
  grab->ShouldRerenderOff();
  grab->Update();
  vtkNew<vtkPNGWriter> writer;
  writer->SetInputConnection(grab->GetOutputPort());
  writer->WriteToMemoryOn();
  // zlib's fastest level: half the encoding time of the default (level 5: 0.07-0.08 s for
  // a 1600 x 900 image here, most of an image's fixed cost), for files 13-27 % larger.
  writer->SetCompressionLevel(1);
  writer->Write();
  vtkUnsignedCharArray* bytes = writer->GetResult();
  if (bytes == nullptr || bytes->GetNumberOfTuples() == 0) throw Error("cannot encode the image as PNG");
  return std::string(reinterpret_cast<const char*>(bytes->GetPointer(0)),
                     static_cast<std::size_t>(bytes->GetNumberOfTuples()));
}

void writeWindowPng(vtkRenderWindow* window, const std::filesystem::path& png) {
  writeFileAtomically(png, encodeWindowPng(window));
}

}  // namespace render_detail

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
