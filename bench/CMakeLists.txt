# Google Benchmark: osteoscale's fit, leave-one-out and mesh transform side by side with
# the peers (Eigen::umeyama, vtkLandmarkTransform, memcpy, vtkSTLReader, vtkIterativeClosestPointTransform,
# vtkThinPlateSplineTransform, Open3D's ICP), in one binary on the same data; and whole commands as processes.
find_package(benchmark REQUIRED)
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonTransforms IOGeometry FiltersGeneral FiltersModeling)
add_executable(osteoscale_bench fit_bench.cpp scale_bench.cpp models_bench.cpp batch_bench.cpp command_bench.cpp)
target_link_libraries(osteoscale_bench PRIVATE osteoscale::cohort osteoscale::pipeline osteoscale::crossval osteoscale::models osteoscale::fit osteoscale::meshio osteoscale::registration fmt::fmt
                      benchmark::benchmark
                      VTK::CommonCore VTK::CommonTransforms VTK::IOGeometry VTK::FiltersGeneral VTK::FiltersModeling Eigen3::Eigen
                      nlohmann_json::nlohmann_json)
target_compile_definitions(osteoscale_bench PRIVATE OSTEOSCALE_SPECIMENS="${PROJECT_SOURCE_DIR}/specimens"
                           OSTEOSCALE_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
# The whole-command cases (command_bench.cpp) run the tool a user runs.
if(TARGET osteoscale)
  target_compile_definitions(osteoscale_bench PRIVATE OSTEOSCALE_EXE="$<TARGET_FILE:osteoscale>")
  add_dependencies(osteoscale_bench osteoscale)
endif()
# Open3D's ICP runs in Debian's python3, where python3-open3d installs it.
if(Python_EXECUTABLE)
  target_compile_definitions(osteoscale_bench PRIVATE OSTEOSCALE_PYTHON="${Python_EXECUTABLE}")
else()
  target_compile_definitions(osteoscale_bench PRIVATE OSTEOSCALE_PYTHON="python3")
endif()
