# Google Benchmark: osteoscale's fit, leave-one-out and mesh transform side by side with
# the peers (Eigen::umeyama, vtkLandmarkTransform, memcpy, vtkSTLReader), in one binary on the same data.
find_package(benchmark REQUIRED)
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonTransforms IOGeometry)
add_executable(osteoscale_bench fit_bench.cpp scale_bench.cpp)
target_link_libraries(osteoscale_bench PRIVATE osteoscale::crossval osteoscale::fit osteoscale::meshio fmt::fmt
                      benchmark::benchmark
                      VTK::CommonCore VTK::CommonTransforms VTK::IOGeometry Eigen3::Eigen)
