# Google Benchmark: osteoscale's fit, leave-one-out and mesh transform side by side with
# the peers (Eigen::umeyama, vtkLandmarkTransform, memcpy, vtkSTLReader, vtkIterativeClosestPointTransform,
# vtkThinPlateSplineTransform), in one binary on the same data.
find_package(benchmark REQUIRED)
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonTransforms IOGeometry FiltersGeneral)
add_executable(osteoscale_bench fit_bench.cpp scale_bench.cpp models_bench.cpp batch_bench.cpp)
target_link_libraries(osteoscale_bench PRIVATE osteoscale::pipeline osteoscale::crossval osteoscale::models osteoscale::fit osteoscale::meshio osteoscale::registration fmt::fmt
                      benchmark::benchmark
                      VTK::CommonCore VTK::CommonTransforms VTK::IOGeometry VTK::FiltersGeneral Eigen3::Eigen)
target_compile_definitions(osteoscale_bench PRIVATE OSTEOSCALE_SPECIMENS="${PROJECT_SOURCE_DIR}/specimens")
