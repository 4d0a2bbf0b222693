// The VTK back end of mesh I/O: XML PolyData (.vtp), OpenSim's geometry format, and
// binary STL, through VTK's own readers and writer. VTK reports problems through its output window rather than by exceptions
// (its XML parser even from objects nobody can observe), so while a file is read the
// output window is replaced by one that collects the text for the MeshError message.

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/meshio/mesh_io.h"

#include "mesh_formats.h"
#include "mesh_vtk.h"

#include <fmt/format.h>
#include <mutex>
#include <vtkCellArray.h>
#include <vtkCellArrayIterator.h>
#include <vtkDoubleArray.h>
#include <vtkFloatArray.h>
#include <vtkPointData.h>
#include <vtkFieldData.h>
#include <vtkStringArray.h>
#include <vtkLogger.h>
#include <vtkOutputWindow.h>
#include <vtkIdList.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <vtkQuadricDecimation.h>
#include <vtkTriangleFilter.h>
#include <vtkSTLReader.h>
#include <vtkXMLPolyDataReader.h>
#include <vtkXMLPolyDataWriter.h>

#include <pugixml.hpp>

#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace osteoscale::meshio_detail {

namespace {

/// Collects what VTK would print, while it is installed.
class CollectingOutputWindow : public vtkOutputWindow {
 public:
  static CollectingOutputWindow* New() { return new CollectingOutputWindow; }
  void DisplayText(const char* text) override {
    if (text == nullptr || messages.size() > 2000) return;
    std::string line = text;
    // VTK's messages start with the source file and object; keep the first line after it.
    if (const auto colon = line.find("): "); colon != std::string::npos) line = line.substr(colon + 3);
    line = line.substr(0, line.find('\n'));
    while (!line.empty() && line.back() == ' ') line.pop_back();
    // The pipeline's own "returned failure for request" only repeats the reader's reason.
    if (line.rfind("Algorithm ", 0) == 0 && line.find("returned failure") != std::string::npos) return;
    if (!messages.empty()) messages += "; ";
    messages += line;
  }
  std::string messages;
};

/// Installs a CollectingOutputWindow for its lifetime.
class ScopedOutputCapture {
 public:
  // VTK 9 also logs errors to stderr through vtkLogger; that is silenced meanwhile. Both
  // are process-wide, so one reader at a time holds them (a batch reads on several threads).
  ScopedOutputCapture()
      : lock_(mutex()), previous_(vtkOutputWindow::GetInstance()), previous_verbosity_(vtkLogger::GetCurrentVerbosityCutoff()) {
    vtkOutputWindow::SetInstance(window_);
    vtkLogger::SetStderrVerbosity(vtkLogger::VERBOSITY_OFF);
  }
  ~ScopedOutputCapture() {
    vtkOutputWindow::SetInstance(previous_);
    vtkLogger::SetStderrVerbosity(static_cast<vtkLogger::Verbosity>(previous_verbosity_));
  }
  ScopedOutputCapture(const ScopedOutputCapture&) = delete;
  ScopedOutputCapture& operator=(const ScopedOutputCapture&) = delete;
  const std::string& messages() const { return window_->messages; }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
  vtkSmartPointer<vtkOutputWindow> previous_;
  int previous_verbosity_;
  vtkNew<CollectingOutputWindow> window_;
};

}  // namespace

/// The name of the field-data string array in which osteoscale's .vtp files state their
/// unit. OpenSim's own .vtp files state none and are in metres.
constexpr const char* kUnitArray = "length_unit";

namespace {

/// The unit the file states, if any. @throws ParseError for one osteoscale cannot read.
std::optional<LengthUnit> statedUnit(vtkPolyData* data, const std::filesystem::path& path) {
  vtkFieldData* fields = data == nullptr ? nullptr : data->GetFieldData();
  auto* array = fields == nullptr ? nullptr : vtkStringArray::SafeDownCast(fields->GetAbstractArray(kUnitArray));
  if (array == nullptr || array->GetNumberOfValues() == 0) return std::nullopt;
  const std::string text = array->GetValue(0);
  try {
    return parseLengthUnit(text);
  } catch (const Error&) {
    throw ParseError(path.string(), 0, fmt::format("field data '{}' says '{}', not mm, cm or m", kUnitArray, text));
  }
}

}  // namespace

namespace {

/// A reader's output, once VTK has said nothing and it holds triangles.
/// @throws MeshError with VTK's messages, or naming the empty file
vtkPolyData* checkedOutput(const ScopedOutputCapture& capture, vtkPolyData* data, const std::filesystem::path& path) {
  if (!capture.messages().empty()) {
    throw MeshError(fmt::format("cannot read mesh '{}': {}", path.string(), capture.messages()));
  }
  if (data == nullptr || data->GetNumberOfPolys() == 0) {
    throw MeshError(fmt::format("mesh '{}' holds no triangles ({} points)", path.string(),
                                data == nullptr ? 0 : data->GetNumberOfPoints()));
  }
  return data;
}

/// The triangles of @p data's polygons (other cells skipped), each corner's point id as
/// @p vertex maps it; with @p drop_degenerate, a triangle whose corners then coincide is
/// dropped (a weld's), else kept for the defect counts to report.
template <typename VertexOf>
Eigen::Matrix3Xi triangles(vtkPolyData* data, VertexOf vertex, bool drop_degenerate) {
  vtkCellArray* polys = data->GetPolys();
  Eigen::Matrix3Xi faces(3, polys->GetNumberOfCells());
  Eigen::Index f = 0;
  const auto iterator = vtk::TakeSmartPointer(polys->NewIterator());
  for (iterator->GoToFirstCell(); !iterator->IsDoneWithTraversal(); iterator->GoToNextCell()) {
    vtkIdType size = 0;
    const vtkIdType* ids = nullptr;
    iterator->GetCurrentCell(size, ids);
    if (size != 3) continue;
    const Eigen::Vector3i face(vertex(ids[0]), vertex(ids[1]), vertex(ids[2]));
    if (drop_degenerate && (face(0) == face(1) || face(0) == face(2) || face(1) == face(2))) continue;
    faces.col(f++) = face;
  }
  faces.conservativeResize(3, f);
  return faces;
}

/// The triangles of @p data as a TriangleMesh in mm.
TriangleMesh fromPolyData(vtkPolyData* data, const std::string& origin, LengthUnit unit) {
  TriangleMesh mesh;
  mesh.origin = origin;
  mesh.file_unit = unit;
  const double to_mm = millimetresPer(unit);
  mesh.vertices.resize(3, data->GetNumberOfPoints());
  for (vtkIdType i = 0; i < data->GetNumberOfPoints(); ++i) {
    double p[3];
    data->GetPoint(i, p);
    mesh.vertices.col(i) = to_mm * Eigen::Vector3d(p[0], p[1], p[2]);
  }
  mesh.faces = triangles(data, [](vtkIdType id) { return static_cast<int>(id); }, false);
  return mesh;
}

}  // namespace

TriangleMesh readVtp(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit) {
  const ScopedOutputCapture capture;
  vtkNew<vtkXMLPolyDataReader> reader;
  reader->SetFileName(path.c_str());
  if (reader->CanReadFile(path.c_str()) == 0) {
    throw MeshError(fmt::format("cannot read mesh '{}': not a VTK XML PolyData file", path.string()));
  }
  // Quads and polygons (OpenSim's fibula has both) become triangles; strips too.
  vtkNew<vtkTriangleFilter> triangles;
  triangles->SetInputConnection(reader->GetOutputPort());
  triangles->PassVertsOff();
  triangles->PassLinesOff();
  triangles->Update();
  vtkPolyData* data = checkedOutput(capture, triangles->GetOutput(), path);
  const std::optional<LengthUnit> stated = statedUnit(reader->GetOutput(), path);
  if (stated && declared_unit && *stated != *declared_unit) {
    throw ParseError(path.string(), 0,
                     fmt::format("the file states its unit is {}, but {} was declared", unitName(*stated),
                                 unitName(*declared_unit)));
  }
  // OpenSim's convention: geometry files are in metres.
  const LengthUnit unit = stated ? *stated : declared_unit.value_or(LengthUnit::Metre);
  return fromPolyData(data, path.string(), unit);
}

namespace {

/// Corners welded where they coincide exactly: each corner's vertex, and each vertex's
/// first corner, vertices numbered in the order of first appearance.
struct Weld {
  std::vector<std::uint32_t> vertex_of_corner;
  std::vector<std::uint32_t> first_corner;
};

/// Welds the @p corners points of @p coordinates (x, y, z floats each).
Weld weldCorners(const float* coordinates, std::size_t corners) {
  // Open addressing over the distinct points, keyed by their coordinates (0 and -0 alike,
  // as float comparison has them): each slot holds a welded vertex's index.
  constexpr std::uint32_t kEmpty = std::numeric_limits<std::uint32_t>::max();
  std::size_t slots = 16;
  while (slots < 2 * corners) slots *= 2;
  std::vector<std::uint32_t> table(slots, kEmpty);
  Weld weld;
  weld.vertex_of_corner.resize(corners);
  const auto bits = [](float value) {
    const float canonical = value == 0.0f ? 0.0f : value;
    std::uint32_t b = 0;
    std::memcpy(&b, &canonical, sizeof b);
    return std::uint64_t{b};
  };
  for (std::size_t c = 0; c < corners; ++c) {
    const float* p = &coordinates[3 * c];
    std::uint64_t hash = (bits(p[0]) * 0x9E3779B97F4A7C15ULL) ^ (bits(p[1]) * 0xC2B2AE3D27D4EB4FULL) ^
                         (bits(p[2]) * 0x165667B19E3779F9ULL);
    hash ^= hash >> 29;
    std::size_t slot = static_cast<std::size_t>(hash) & (slots - 1);
    for (;; slot = (slot + 1) & (slots - 1)) {
      if (table[slot] == kEmpty) {
        table[slot] = static_cast<std::uint32_t>(weld.first_corner.size());
        weld.first_corner.push_back(static_cast<std::uint32_t>(c));
        break;
      }
      const float* q = &coordinates[3 * weld.first_corner[table[slot]]];
      if (q[0] == p[0] && q[1] == p[1] && q[2] == p[2]) break;
    }
    weld.vertex_of_corner[c] = table[slot];
  }
  return weld;
}

/// The triangles of an STL as VTK reads it without merging (three points a facet), as a
/// TriangleMesh in mm whose coincident corners are welded: exactly what vtkSTLReader's own
/// merging gives (vertices in the order of first appearance, facets whose corners then
/// coincide dropped; a test holds the two equal), in a fraction of its time. Its
/// vtkMergePoints was most of a CT segmentation's reading (docs/performance.md), and ran
/// under the lock that VTK's output capture holds, so two meshes could not be read at once.
TriangleMesh weldedTriangles(vtkPolyData* data, const std::string& origin, LengthUnit unit) {
  const vtkIdType corners = data->GetNumberOfPoints();
  // The file's floats, as the reader holds them (a copy only if it held them otherwise).
  std::vector<float> copied;
  const float* coordinates = nullptr;
  if (auto* floats = vtkFloatArray::SafeDownCast(data->GetPoints()->GetData());
      floats != nullptr && floats->GetNumberOfComponents() == 3) {
    coordinates = floats->GetPointer(0);
  } else {
    copied.resize(3 * static_cast<std::size_t>(corners));
    for (vtkIdType i = 0; i < corners; ++i) {
      double p[3];
      data->GetPoint(i, p);
      for (int k = 0; k < 3; ++k) copied[3 * static_cast<std::size_t>(i) + static_cast<std::size_t>(k)] = static_cast<float>(p[k]);
    }
    coordinates = copied.data();
  }
  const Weld weld = weldCorners(coordinates, static_cast<std::size_t>(corners));
  TriangleMesh mesh;
  mesh.origin = origin;
  mesh.file_unit = unit;
  const double to_mm = millimetresPer(unit);
  mesh.vertices.resize(3, static_cast<Eigen::Index>(weld.first_corner.size()));
  for (std::size_t v = 0; v < weld.first_corner.size(); ++v) {
    const float* p = &coordinates[3 * weld.first_corner[v]];
    mesh.vertices.col(static_cast<Eigen::Index>(v)) = to_mm * Eigen::Vector3d(p[0], p[1], p[2]);
  }
  mesh.faces = triangles(
      data, [&](vtkIdType id) { return static_cast<int>(weld.vertex_of_corner[static_cast<std::size_t>(id)]); }, true);
  return mesh;
}

}  // namespace

TriangleMesh readStl(const std::filesystem::path& path, LengthUnit unit) {
  vtkNew<vtkSTLReader> reader;
  {
    const ScopedOutputCapture capture;
    reader->SetFileName(path.c_str());
    reader->MergingOff();  // welded below, outside the capture's lock
    reader->Update();
    checkedOutput(capture, reader->GetOutput(), path);
  }
  return weldedTriangles(reader->GetOutput(), path.string(), unit);
}

TriangleMesh readStlMergedByVtk(const std::filesystem::path& path, LengthUnit unit) {
  const ScopedOutputCapture capture;
  vtkNew<vtkSTLReader> reader;
  reader->SetFileName(path.c_str());
  reader->MergingOn();
  reader->Update();
  return fromPolyData(checkedOutput(capture, reader->GetOutput(), path), path.string(), unit);
}

vtkSmartPointer<vtkPolyData> toVtkPolyData(const TriangleMesh& mesh, double scale) {
  vtkNew<vtkPoints> points;
  points->SetDataTypeToDouble();
  for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
    points->InsertNextPoint(mesh.vertices(0, v) * scale, mesh.vertices(1, v) * scale, mesh.vertices(2, v) * scale);
  }
  vtkNew<vtkCellArray> polys;
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    const vtkIdType ids[3] = {mesh.faces(0, f), mesh.faces(1, f), mesh.faces(2, f)};
    polys->InsertNextCell(3, ids);
  }
  auto data = vtkSmartPointer<vtkPolyData>::New();
  data->SetPoints(points);
  data->SetPolys(polys);
  return data;
}

namespace {

/// @p xml, VTK's XML, without the <InformationKey> elements VTK 9 writes into the points'
/// DataArray (their cached L2 norm range): an array holding an element is not a value to
/// Simbody's reader, so OpenSim could not show the mesh (docs/meshes.md, "Writing").
std::string withoutInformationKeys(const std::string& xml, const std::filesystem::path& path) {
  if (xml.find("<InformationKey") == std::string::npos) return xml;
  pugi::xml_document document;
  if (!document.load_buffer(xml.data(), xml.size(), pugi::parse_default | pugi::parse_declaration)) {
    throw MeshError(fmt::format("cannot write '{}': VTK's writer gave XML that does not parse", path.string()));
  }
  for (const pugi::xpath_node key : document.select_nodes("//InformationKey")) key.parent().remove_child(key.node());
  std::ostringstream out;
  document.save(out, "  ");
  return out.str();
}

}  // namespace

void writePolyData(const std::filesystem::path& path, vtkPolyData* data, LengthUnit unit) {
  vtkNew<vtkStringArray> stated_unit;
  stated_unit->SetName(kUnitArray);
  stated_unit->InsertNextValue(std::string(unitName(unit)));
  data->GetFieldData()->AddArray(stated_unit);
  vtkNew<vtkXMLPolyDataWriter> writer;
  writer->SetInputData(data);
  writer->SetDataModeToAscii();
  writer->WriteToOutputStringOn();
  if (writer->Write() == 0) {
    throw MeshError(fmt::format("cannot write '{}': VTK's writer failed", path.string()));
  }
  writeFileAtomically(path, withoutInformationKeys(writer->GetOutputString(), path));
}

void writeVtp(const std::filesystem::path& path, const TriangleMesh& mesh, LengthUnit unit) {
  writePolyData(path, toVtkPolyData(mesh, 1.0 / millimetresPer(unit)), unit);
}

}  // namespace osteoscale::meshio_detail

namespace osteoscale {

TriangleMesh decimateForDisplay(const TriangleMesh& mesh, Eigen::Index max_faces) {
  if (max_faces <= 0 || mesh.faceCount() <= max_faces) return mesh;
  vtkNew<vtkQuadricDecimation> decimation;
  decimation->SetInputData(meshio_detail::toVtkPolyData(mesh, 1.0));
  decimation->SetTargetReduction(1.0 - static_cast<double>(max_faces) / static_cast<double>(mesh.faceCount()));
  decimation->VolumePreservationOn();
  decimation->Update();
  TriangleMesh out = meshio_detail::fromPolyData(decimation->GetOutput(), mesh.origin, LengthUnit::Millimetre);
  out.file_unit = mesh.file_unit;
  return out;
}

void writePointCloudVtp(const std::filesystem::path& path, const PointCloud& cloud, LengthUnit unit) {
  const std::size_t n = cloud.points.size();
  const double scale = 1.0 / millimetresPer(unit);
  vtkNew<vtkPoints> points;
  points->SetDataTypeToDouble();
  vtkNew<vtkCellArray> vertices;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = scale * cloud.points[i];
    const vtkIdType id = points->InsertNextPoint(p.x(), p.y(), p.z());
    vertices->InsertNextCell(1, &id);
  }
  vtkNew<vtkPolyData> data;
  data->SetPoints(points);
  data->SetVerts(vertices);
  const auto check = [&](const std::string& name, std::size_t size) {
    if (size != n) {
      throw InvalidArgumentError(fmt::format("point array '{}' has {} values for {} points", name, size, n));
    }
  };
  for (const auto& [name, values] : cloud.numbers) {
    check(name, values.size());
    vtkNew<vtkDoubleArray> array;
    array->SetName(name.c_str());
    for (double v : values) array->InsertNextValue(v);
    data->GetPointData()->AddArray(array);
  }
  for (const auto& [name, values] : cloud.labels) {
    check(name, values.size());
    vtkNew<vtkStringArray> array;
    array->SetName(name.c_str());
    for (const std::string& v : values) array->InsertNextValue(v);
    data->GetPointData()->AddArray(array);
  }
  meshio_detail::writePolyData(path, data, unit);
}

}  // namespace osteoscale
