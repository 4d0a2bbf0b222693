#include "osteoscale/meshio/mesh.h"
#include "osteoscale/meshio/mesh_io.h"
#include "mesh_formats.h"
#include "mesh_shapes.h"
#include "test_support.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <random>

namespace osteoscale {
namespace {

namespace fs = std::filesystem;
using testing::makeCube;
using testing::makeSphere;


class ScratchFolder {
 public:
  ScratchFolder() : path_(fs::temp_directory_path() / ("osteoscale-meshio-" + std::to_string(::getpid()))) {
    fs::create_directories(path_);
  }
  ~ScratchFolder() { fs::remove_all(path_); }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

TEST(MeshGeometry, SignedVolumeOfClosedMeshes) {
  EXPECT_NEAR(signedVolume(makeCube(10.0)), 1000.0, 1e-9);
  const MeshDiagnostics d = diagnoseMesh(makeCube(10.0));
  EXPECT_TRUE(d.closed());
  EXPECT_EQ(d.degenerate_faces, 0);
  const TriangleMesh sphere = makeSphere(20.0, 4);
  // An inscribed polyhedron: slightly less than 4/3 pi r^3.
  const double exact = 4.0 / 3.0 * M_PI * 8000.0;
  EXPECT_LT(signedVolume(sphere), exact);
  EXPECT_GT(signedVolume(sphere), 0.99 * exact);
  EXPECT_TRUE(diagnoseMesh(sphere).closed());
}

TEST(MeshGeometry, DiagnosesOpenAndDegenerateMeshes) {
  TriangleMesh open = makeCube(10.0);
  open.faces.conservativeResize(3, 10);
  EXPECT_EQ(diagnoseMesh(open).boundary_edges, 4);
  TriangleMesh degenerate = makeCube(10.0);
  degenerate.faces.col(0) = Eigen::Vector3i(1, 1, 2);
  EXPECT_EQ(diagnoseMesh(degenerate).degenerate_faces, 1);
}

/// The definition, written out with a tree of edges and a set of faces: the twin that
/// diagnoseMesh()'s sorted keys are checked against.
MeshDiagnostics diagnoseByDefinition(const TriangleMesh& mesh) {
  MeshDiagnostics d;
  std::map<std::pair<int, int>, int> edge_uses;
  std::map<std::array<int, 3>, int> face_uses;
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    std::array<int, 3> face{mesh.faces(0, f), mesh.faces(1, f), mesh.faces(2, f)};
    for (int k = 0; k < 3; ++k) {
      const int u = face[k], v = face[(k + 1) % 3];
      ++edge_uses[{std::min(u, v), std::max(u, v)}];
    }
    std::sort(face.begin(), face.end());
    if (face_uses[face]++ > 0) ++d.duplicate_faces;
  }
  for (const auto& [edge, uses] : edge_uses) {
    d.boundary_edges += uses == 1;
    d.non_manifold_edges += uses > 2;
  }
  return d;
}

TEST(MeshGeometry, DefectCountsAgreeWithTheirDefinitionOnDirtyMeshes) {
  std::mt19937_64 rng(17);
  for (int trial = 0; trial < 20; ++trial) {
    TriangleMesh mesh = makeSphere(30.0, 2);
    std::uniform_int_distribution<Eigen::Index> face(0, mesh.faceCount() - 1);
    std::uniform_int_distribution<int> vertex(0, static_cast<int>(mesh.vertexCount()) - 1);
    const Eigen::Index extra = 25;
    mesh.faces.conservativeResize(3, mesh.faceCount() + extra);
    for (Eigen::Index k = 0; k < extra; ++k) {
      const Eigen::Index copied = face(rng);
      Eigen::Vector3i f = mesh.faces.col(copied);
      if (k % 3 == 0) std::swap(f[0], f[1]);     // the same face, wound the other way
      if (k % 3 == 1) f[2] = vertex(rng);        // a fin on an existing edge: non-manifold
      mesh.faces.col(mesh.faceCount() - extra + k) = f;
    }
    const MeshDiagnostics fast = diagnoseMesh(mesh), slow = diagnoseByDefinition(mesh);
    EXPECT_EQ(fast.duplicate_faces, slow.duplicate_faces) << trial;
    EXPECT_EQ(fast.non_manifold_edges, slow.non_manifold_edges) << trial;
    EXPECT_EQ(fast.boundary_edges, slow.boundary_edges) << trial;
    EXPECT_GT(fast.duplicate_faces, 0);
    EXPECT_GT(fast.non_manifold_edges, 0);
    EXPECT_FALSE(fast.clean());
  }
}

TEST(MeshGeometry, OnlyAVolumeNeedsACleanSurface) {
  const TriangleMesh cube = makeCube(10.0);
  EXPECT_NEAR(enclosedVolume(cube), 1000.0, 1e-9);
  TriangleMesh doubled = cube;
  doubled.faces.conservativeResize(3, 13);
  doubled.faces.col(12) = cube.faces.col(0);
  const MeshDiagnostics d = diagnoseMesh(doubled);
  EXPECT_EQ(d.duplicate_faces, 1);
  EXPECT_EQ(d.non_manifold_edges, 3);  // each edge of the doubled face has three faces
  EXPECT_THROW_WITH(enclosedVolume(doubled), InvalidArgumentError, "1 duplicate face(s)");
  EXPECT_THROW_WITH(enclosedVolume(doubled), InvalidArgumentError, "3 non-manifold edge(s)");
  const auto warnings = meshDefectWarnings("cube", d);
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_NE(warnings[0].message.find("Remove Duplicate Faces"), std::string::npos) << warnings[0].message;
  EXPECT_EQ(warnings[0].code, "mesh.duplicate_faces");
  EXPECT_EQ(warnings[0].severity, Severity::Low);  // a closest point does not mind it
  // Nearest points and mapping do not mind.
  EXPECT_NEAR(closestSurfacePoint(doubled, Eigen::Vector3d(8, 0, 0)).distance, 3.0, 1e-12);
  EXPECT_NEAR(SurfaceIndex(doubled).closest(Eigen::Vector3d(8, 0, 0)).distance, 3.0, 1e-12);
}

TEST(MeshGeometry, PointsFarFromTheirBoneNameTheUnitMixUp) {
  const TriangleMesh bone = makeCube(300.0);  // mm
  const SurfaceIndex index(bone);
  std::vector<Eigen::Vector3d> near{{150, 0, 0}, {0, 149, 3}, {-151, 20, 20}}, in_metres;
  for (const auto& p : near) in_metres.push_back(p / 1000.0 + Eigen::Vector3d(0, 0, 0.1));
  EXPECT_FALSE(farFromMeshWarning(bone, index, near, "near", LengthUnit::Millimetre));
  const std::optional<Warning> far = farFromMeshWarning(bone, index, in_metres, "the tibia's points", LengthUnit::Millimetre);
  ASSERT_TRUE(far);
  EXPECT_EQ(far->code, "points.off_mesh");
  EXPECT_EQ(far->severity, Severity::High);
  const std::string& warning = far->message;
  EXPECT_NE(warning.find("the tibia's points lie a median 149.8 mm"), std::string::npos) << warning;
  EXPECT_NE(warning.find("as between m and mm"), std::string::npos) << warning;
}

TEST(MeshGeometry, AMirrorKeepsNormalsOutward) {
  std::mt19937_64 rng(51);
  const TriangleMesh sphere = makeSphere(15.0, 2);
  const double volume = signedVolume(sphere);
  for (MirrorPlane plane : {MirrorPlane::X, MirrorPlane::Y, MirrorPlane::Z}) {
    SimilarityTransform mirror;
    mirror.scale = 1.5;
    mirror.rotation = testing::randomRotation(rng) * reflectionMatrix(plane);
    mirror.translation = Eigen::Vector3d(100, -20, 3);
    const TriangleMesh mirrored = transformMesh(sphere, mirror);
    EXPECT_NEAR(signedVolume(mirrored), std::pow(1.5, 3) * volume, 1e-9 * volume);
    // Without the winding flip the volume would be negative.
    TriangleMesh unflipped = mirrored;
    unflipped.faces = sphere.faces;
    EXPECT_LT(signedVolume(unflipped), 0.0);
  }
  SimilarityTransform proper;
  proper.rotation = testing::randomRotation(rng);
  EXPECT_EQ(transformMesh(sphere, proper).faces, sphere.faces);
}

TEST(MeshGeometry, ClosestPointsOnACubeAreExact) {
  const TriangleMesh cube = makeCube(10.0);  // [-5, 5]^3
  EXPECT_NEAR(closestSurfacePoint(cube, Eigen::Vector3d(8, 1, 2)).distance, 3.0, 1e-12);
  EXPECT_NEAR(closestSurfacePoint(cube, Eigen::Vector3d(0, 0, 4)).distance, 1.0, 1e-12);  // inside
  EXPECT_NEAR(closestSurfacePoint(cube, Eigen::Vector3d(8, 9, 9)).distance, std::sqrt(9.0 + 16.0 + 16.0), 1e-12);
  EXPECT_LT((closestSurfacePoint(cube, Eigen::Vector3d(8, 9, 9)).position - Eigen::Vector3d(5, 5, 5)).norm(), 1e-12);
  EXPECT_NEAR(closestSurfacePoint(cube, Eigen::Vector3d(7, 7, 0)).distance, std::sqrt(8.0), 1e-12);  // an edge
}

TEST(MeshGeometry, ClosestPointsOnASphereMatchTheRadius) {
  const TriangleMesh sphere = makeSphere(30.0, 4);
  std::mt19937_64 rng(52);
  std::normal_distribution<double> normal;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d direction = testing::draw3(normal, rng).normalized();
    const double r = 10.0 + 40.0 * (i % 5);
    // The polyhedron lies within 30 (1 - cos(edge/2r)) < 0.1 mm of the sphere.
    EXPECT_NEAR(closestSurfacePoint(sphere, r * direction).distance, std::abs(r - 30.0), 0.1) << r;
  }
}

TEST(MeshGeometry, TheSurfaceIndexFindsWhatCheckingEveryFaceFinds) {
  // Its brute-force twin: inside, outside, near and far, on a sphere and a cube.
  std::mt19937_64 rng(53);
  std::normal_distribution<double> normal;
  for (const TriangleMesh& mesh : {makeSphere(30.0, 4), makeCube(10.0)}) {
    const SurfaceIndex index(mesh);
    for (int i = 0; i < 300; ++i) {
      const Eigen::Vector3d query = (5.0 + 40.0 * (i % 7)) * testing::draw3(normal, rng);
      const SurfacePoint fast = index.closest(query);
      const SurfacePoint brute = closestSurfacePoint(mesh, query);
      // The same distance to rounding; the point may be another face's where two are equally close.
      EXPECT_NEAR(fast.distance, brute.distance, 1e-9 * (1.0 + brute.distance)) << i;
      EXPECT_NEAR((fast.position - query).norm(), fast.distance, 1e-9 * (1.0 + brute.distance)) << i;
      ASSERT_GE(fast.face, 0);
    }
  }
  TriangleMesh empty;
  EXPECT_THROW(SurfaceIndex{empty}, InvalidArgumentError);
}

TEST(MeshGeometry, ClosestPointOnTriangleBeatsDenseSampling) {
  std::mt19937_64 rng(53);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Matrix3Xd tri = testing::randomPoints(rng, 3, 10.0);
    const Eigen::Vector3d p = testing::randomPoints(rng, 1, 30.0).col(0);
    const Eigen::Vector3d q = closestPointOnTriangle(p, tri.col(0), tri.col(1), tri.col(2));
    double sampled = std::numeric_limits<double>::infinity();
    const int n = 200;
    for (int i = 0; i <= n; ++i) {
      for (int j = 0; i + j <= n; ++j) {
        const Eigen::Vector3d s = tri.col(0) + (tri.col(1) - tri.col(0)) * i / n + (tri.col(2) - tri.col(0)) * j / n;
        sampled = std::min(sampled, (s - p).norm());
      }
    }
    EXPECT_LE((q - p).norm(), sampled + 1e-12);
    EXPECT_GT((q - p).norm(), sampled - 0.1);  // the grid spacing bounds the gap
  }
}

TEST(MeshGeometry, LandmarkDistancesAndSnapping) {
  const TriangleMesh cube = makeCube(10.0);
  LandmarkSet set;
  set.landmarks.push_back({"on", Eigen::Vector3d(5, 0, 0), 1.0, {}});
  set.landmarks.push_back({"near", Eigen::Vector3d(6, 1, 1), 1.0, {}});
  set.landmarks.push_back({"far", Eigen::Vector3d(0, 0, 12), 1.0, {}});
  set.landmarks.push_back({"missing", Eigen::Vector3d::Constant(std::nan("")), 0.0, {}});
  const auto distances = landmarkSurfaceDistances(cube, set, 2.0);
  EXPECT_NEAR(distances[0].distance, 0.0, 1e-12);
  EXPECT_NEAR(distances[1].distance, 1.0, 1e-12);
  EXPECT_NEAR(distances[2].distance, 7.0, 1e-12);
  EXPECT_FALSE(distances[1].far);
  EXPECT_TRUE(distances[2].far);
  EXPECT_TRUE(std::isnan(distances[3].distance));
  const LandmarkSet snapped = snapLandmarks(cube, set);
  EXPECT_LT((snapped.landmarks[2].position - Eigen::Vector3d(0, 0, 5)).norm(), 1e-12);
  EXPECT_FALSE(snapped.landmarks[3].position.allFinite());
}

TEST(MeshIo, RoundTripThroughEveryWritableFormat) {
  ScratchFolder dir;
  const TriangleMesh sphere = makeSphere(25.0, 2);
  for (const char* name : {"s.stl", "s.ply", "s.obj", "s.vtp"}) {
    writeMesh(dir / name, sphere);
    const TriangleMesh back = readMesh(dir / name);
    EXPECT_EQ(back.vertexCount(), sphere.vertexCount()) << name;
    EXPECT_EQ(back.faceCount(), sphere.faceCount()) << name;
    EXPECT_NEAR(signedVolume(back), signedVolume(sphere), 1e-5 * signedVolume(sphere)) << name;  // float files
    EXPECT_TRUE(diagnoseMesh(back).closed()) << name;
  }
}

TEST(MeshIo, UnitsAreConvertedToMillimetres) {
  ScratchFolder dir;
  writeMesh(dir / "m.stl", makeCube(100.0), LengthUnit::Metre);
  const TriangleMesh metres = readMesh(dir / "m.stl", LengthUnit::Metre);
  EXPECT_NEAR(signedVolume(metres), 1e6, 1e-6 * 1e6);  // float coordinates in the file
  EXPECT_EQ(metres.file_unit, LengthUnit::Metre);
  const TriangleMesh as_mm = readMesh(dir / "m.stl");
  EXPECT_NEAR(signedVolume(as_mm), 1e-3, 1e-8);
  const TriangleMesh gltf = readMesh(std::string(OSTEOSCALE_TEST_DATA) + "/triangle.gltf");
  EXPECT_EQ(gltf.file_unit, LengthUnit::Metre);
  EXPECT_NEAR(gltf.vertices.cwiseAbs().maxCoeff(), 10000.0, 1e-9);  // 10 m
  EXPECT_THROW_WITH(readMesh(std::string(OSTEOSCALE_TEST_DATA) + "/triangle.gltf", LengthUnit::Millimetre), ParseError,
                    "glTF files are in metres by specification");
}

TEST(MeshIo, VtpIsInMetresUnlessItStatesItsUnit) {
  // OpenSim's geometry states no unit and is in metres.
  const TriangleMesh opensim = readMesh(std::string(OSTEOSCALE_SPECIMENS) + "/gait2392-right/tibia_r.vtp");
  EXPECT_EQ(opensim.file_unit, LengthUnit::Metre);
  EXPECT_NEAR((opensim.vertices.rowwise().maxCoeff() - opensim.vertices.rowwise().minCoeff()).maxCoeff(), 386.749, 1e-3);
  EXPECT_TRUE(opensim.warnings.empty());
  // Read as mm by mistake: a warning that says so.
  const TriangleMesh as_mm = readMesh(std::string(OSTEOSCALE_SPECIMENS) + "/gait2392-right/tibia_r.vtp",
                                      LengthUnit::Millimetre);
  ASSERT_EQ(as_mm.warnings.size(), 1u);
  EXPECT_NE(as_mm.warnings[0].message.find("0.387 mm across, read as mm"), std::string::npos) << as_mm.warnings[0].message;
  EXPECT_NE(as_mm.warnings[0].message.find("--units m"), std::string::npos);
  EXPECT_EQ(as_mm.warnings[0].code, "mesh.size_implausible");
  EXPECT_EQ(as_mm.warnings[0].severity, Severity::High);
  // osteoscale's own .vtp states its unit, so a round trip in mm needs no declaration.
  ScratchFolder dir;
  writeMesh(dir / "mm.vtp", makeCube(100.0), LengthUnit::Millimetre);
  const TriangleMesh back = readMesh(dir / "mm.vtp");
  EXPECT_EQ(back.file_unit, LengthUnit::Millimetre);
  EXPECT_NEAR(signedVolume(back), 1e6, 1e-6);
  EXPECT_THROW_WITH(readMesh(dir / "mm.vtp", LengthUnit::Metre), ParseError,
                    "the file states its unit is mm, but m was declared");
}

TEST(MeshIo, ReadsAsciiStlAndOffAndTriangulatesQuads) {
  ScratchFolder dir;
  std::ofstream(dir / "t.stl") << "solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n"
                                  "   vertex 0 1 0\n  endloop\n endfacet\n facet normal 0 0 1\n  outer loop\n"
                                  "   vertex 1 0 0\n   vertex 1 1 0\n   vertex 0 1 0\n  endloop\n endfacet\nendsolid t\n";
  const TriangleMesh stl = readMesh(dir / "t.stl");
  EXPECT_EQ(stl.faceCount(), 2);
  EXPECT_EQ(stl.vertexCount(), 4);  // shared vertices merged
  std::ofstream(dir / "q.off") << "OFF\n4 1 0\n0 0 0\n2 0 0\n2 2 0\n0 2 0\n4 0 1 2 3\n";
  const TriangleMesh off = readMesh(dir / "q.off");
  EXPECT_EQ(off.faceCount(), 2);  // the quad, triangulated
  EXPECT_EQ(off.vertexCount(), 4);
}

/// A binary STL of the facets @p corners (3 a facet), as float.
void writeBinaryStl(const fs::path& path, const std::vector<std::array<float, 3>>& corners) {
  std::ofstream out(path, std::ios::binary);
  const std::string header(80, ' ');
  out.write(header.data(), 80);
  const auto facets = static_cast<std::uint32_t>(corners.size() / 3);
  out.write(reinterpret_cast<const char*>(&facets), 4);
  for (std::size_t f = 0; f < facets; ++f) {
    const float normal[3] = {0.0f, 0.0f, 0.0f};
    out.write(reinterpret_cast<const char*>(normal), 12);
    for (std::size_t k = 0; k < 3; ++k) out.write(reinterpret_cast<const char*>(corners[3 * f + k].data()), 12);
    const std::uint16_t attribute = 0;
    out.write(reinterpret_cast<const char*>(&attribute), 2);
  }
}

void expectSameMesh(const TriangleMesh& a, const TriangleMesh& b) {
  ASSERT_EQ(a.vertexCount(), b.vertexCount());
  ASSERT_EQ(a.faceCount(), b.faceCount());
  EXPECT_TRUE((a.vertices.array() == b.vertices.array()).all());  // to the bit
  EXPECT_TRUE((a.faces.array() == b.faces.array()).all());
}

// The STL weld against VTK's own merging, which it replaces: the same vertices in the same
// order and the same faces, on a real bone and on facets made to test its edges: shared
// corners, a facet that welds to a segment, 0 and -0, a repeated facet.
TEST(MeshIo, TheStlWeldIsWhatVtksMergingGives) {
  const std::string bone = std::string(OSTEOSCALE_SPECIMENS) + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl";
  expectSameMesh(meshio_detail::readStl(bone, LengthUnit::Millimetre),
                 meshio_detail::readStlMergedByVtk(bone, LengthUnit::Millimetre));
  ScratchFolder dir;
  const std::vector<std::array<float, 3>> corners{
      {0, 0, 0},     {1, 0, 0},     {0, 1, 0},      // a facet
      {1, 0, 0},     {1, 1, 0},     {0, 1, 0},      // sharing an edge
      {1, 1, 0},     {1, 1, 0},     {2, 2, 2},      // welds to a segment: dropped
      {-0.0f, 0, 0}, {0, 0, 1},     {1, 0, 0},      // -0 is 0
      {1, 0, 0},     {1, 1, 0},     {0, 1, 0},      // a repeated facet is kept
      {0.1f, 0.2f, 0.3f}, {0.1f, 0.2f, std::nextafter(0.3f, 1.0f)}, {5, 5, 5}};  // one float apart: two vertices
  writeBinaryStl(dir / "edges.stl", corners);
  const TriangleMesh welded = meshio_detail::readStl(dir / "edges.stl", LengthUnit::Millimetre);
  expectSameMesh(welded, meshio_detail::readStlMergedByVtk(dir / "edges.stl", LengthUnit::Millimetre));
  EXPECT_EQ(welded.faceCount(), 5);
  EXPECT_EQ(welded.vertexCount(), 9);  // (2,2,2) of the dropped facet is kept, as VTK keeps it
}

TEST(MeshIo, ErrorsCarryTheReadersMessage) {
  ScratchFolder dir;
  EXPECT_THROW_WITH(readMesh(dir / "none.stl"), IoError, "cannot read");
  std::ofstream(dir / "empty.stl").close();
  EXPECT_THROW_WITH(readMesh(dir / "empty.stl"), MeshError, "cannot read mesh");
  std::ofstream(dir / "garbage.ply") << "\x01\x02 this is not a mesh \xff\n";
  EXPECT_THROW_WITH(readMesh(dir / "garbage.ply"), MeshError, "garbage.ply");
  std::ofstream(dir / "garbage.vtp") << "<VTKFile type='PolyData'><broken";
  EXPECT_THROW_WITH(readMesh(dir / "garbage.vtp"), MeshError, "garbage.vtp");
  std::ofstream(dir / "points.off") << "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n";
  EXPECT_THROW_WITH(readMesh(dir / "points.off"), MeshError, "points.off");
  EXPECT_THROW_WITH(writeMesh(dir / "x.3ds", makeCube(1.0)), MeshError, "use .stl, .ply, .obj or .vtp");
}

}  // namespace
}  // namespace osteoscale

namespace osteoscale {
namespace {

TEST(DecimateForDisplay, KeepsTheBoundAndStaysOnTheSurface) {
  // The Visible Human tibia, 60,362 triangles with edges of about 1.3 mm, to a third: each
  // kept vertex stays within a fifth of an edge of the surface, and the volume within half
  // a percent.
  const TriangleMesh tibia = readMesh(std::string(OSTEOSCALE_SPECIMENS) + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl");
  const TriangleMesh shown = decimateForDisplay(tibia, 20000);
  EXPECT_LE(shown.faceCount(), 20000);
  EXPECT_GT(shown.faceCount(), 18000);  // not far below what was asked
  const SurfaceIndex index(tibia);
  double worst = 0.0;
  for (Eigen::Index v = 0; v < shown.vertexCount(); ++v) {
    worst = std::max(worst, index.closest(shown.vertices.col(v)).distance);
  }
  EXPECT_LT(worst, 0.25);  // a fifth of an edge (0.085 mm measured)
  RecordProperty("worst_mm", std::to_string(worst));
  EXPECT_NEAR(signedVolume(shown), signedVolume(tibia), 0.005 * signedVolume(tibia));
  const TriangleMesh small = makeSphere(10.0, 1);
  const TriangleMesh same = decimateForDisplay(small, 20000);
  EXPECT_EQ(same.vertices, small.vertices);
  EXPECT_EQ(same.faces, small.faces);
}

TEST(EncodeGlb, ReadsBackAsTheMeshesInMillimetres) {
  ScratchFolder dir;
  const TriangleMesh sphere = makeSphere(25.0, 2);
  TriangleMesh moved = makeSphere(10.0, 1);
  moved.vertices.colwise() += Eigen::Vector3d(100.0, -20.0, 5.0);
  const std::string glb = encodeGlb({{"subject", &sphere}, {"mapped_specimen", &moved}});
  ASSERT_GE(glb.size(), 12u);
  EXPECT_EQ(glb.substr(0, 4), "glTF");  // the binary glTF magic
  {
    std::ofstream out(dir / "scene.glb", std::ios::binary);
    out << glb;
  }
  // readMesh() welds the two into one mesh, in mm (glTF is in metres): every vertex of
  // both comes back, to float precision.
  const TriangleMesh back = readMesh(dir / "scene.glb");
  EXPECT_EQ(back.faceCount(), sphere.faceCount() + moved.faceCount());
  const SurfaceIndex index(back);
  for (const TriangleMesh* mesh : {&sphere, static_cast<const TriangleMesh*>(&moved)}) {
    for (Eigen::Index v = 0; v < mesh->vertexCount(); ++v) {
      EXPECT_LT(index.closest(mesh->vertices.col(v)).distance, 1e-4) << v;
    }
  }
  EXPECT_NEAR(signedVolume(back), signedVolume(sphere) + signedVolume(moved), 1e-5 * signedVolume(sphere));
}

}  // namespace
}  // namespace osteoscale
