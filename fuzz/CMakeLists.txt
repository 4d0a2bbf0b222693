# libFuzzer targets for every parser of user files. A project of its own, built with
# clang (scripts/fuzz.sh): the parsers' sources are compiled here with
# -fsanitize=fuzzer,address,undefined.
cmake_minimum_required(VERSION 3.21)
project(osteoscale_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3.9 REQUIRED)
find_package(pugixml REQUIRED)
find_package(tomlplusplus 3 REQUIRED)
find_package(Threads REQUIRED)

set(LIB ${CMAKE_CURRENT_SOURCE_DIR}/../lib)
add_library(parsers STATIC
  ${LIB}/src/core/error.cpp ${LIB}/src/core/atomic_file.cpp ${LIB}/src/core/units.cpp ${LIB}/src/core/text_fields.cpp
  ${LIB}/src/core/version.cpp ${LIB}/src/core/statistics.cpp ${LIB}/src/core/warning.cpp
  ${LIB}/src/landmarks/landmark_set.cpp ${LIB}/src/landmarks/csv_fields.cpp ${LIB}/src/landmarks/csv.cpp
  ${LIB}/src/landmarks/slicer_json.cpp ${LIB}/src/landmarks/slicer_fcsv.cpp ${LIB}/src/landmarks/meshlab_pp.cpp
  ${LIB}/src/landmarks/formats.cpp ${LIB}/src/landmarks/matching.cpp
  ${LIB}/src/fit/moments.cpp ${LIB}/src/fit/quaternion_solver.cpp ${LIB}/src/fit/similarity_fit.cpp
  ${LIB}/src/fit/helical.cpp ${LIB}/src/fit/error_prediction.cpp ${LIB}/src/fit/surface_error_evaluation.cpp
  ${LIB}/src/models/point_model.cpp ${LIB}/src/models/linear_smoothers.cpp ${LIB}/src/models/model_selection.cpp
  ${LIB}/src/scaling/atlas_csv.cpp ${LIB}/src/scaling/scale_atlas.cpp
  ${LIB}/src/opensim/osim_model.cpp ${LIB}/src/opensim/osim_functions.cpp ${LIB}/src/opensim/osim_fitted_model.cpp
  ${LIB}/src/opensim/osim_xml.cpp ${LIB}/src/opensim/osim_mechanics.cpp ${LIB}/src/opensim/osim_kinematics.cpp
  ${LIB}/src/opensim/osim_scale_tool.cpp ${LIB}/src/opensim/osim_wrapping.cpp
  ${LIB}/src/meshio/landmark_rules.cpp ${LIB}/src/meshio/mesh_geometry.cpp
  ${LIB}/src/report/fit_json.cpp ${LIB}/src/report/json_format.cpp ${LIB}/src/report/model_report.cpp
  ${LIB}/src/report/warning_json.cpp ${LIB}/src/crossval/leave_one_out.cpp
  ${LIB}/src/pipeline/study.cpp)
target_include_directories(parsers PRIVATE ${LIB}/src)
set_source_files_properties(${LIB}/src/core/version.cpp PROPERTIES COMPILE_DEFINITIONS
  "OSTEOSCALE_VERSION=\"fuzz\";OSTEOSCALE_GIT_DESCRIBE=\"\"")
target_include_directories(parsers PUBLIC ${LIB}/include)
target_link_libraries(parsers PUBLIC Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json pugixml::pugixml
                      tomlplusplus::tomlplusplus Threads::Threads)
set(SANITIZE -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1)
target_compile_options(parsers PRIVATE ${SANITIZE})

set(index 0)
foreach(target landmark_csv slicer_json slicer_fcsv meshlab_pp atlas_csv study_toml study_json fit_json osim)
  math(EXPR index "${index} + 1")
  add_executable(fuzz_${target} fuzz_parser.cpp)
  target_compile_definitions(fuzz_${target} PRIVATE OSTEOSCALE_FUZZ_PARSER=${index})
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -g -O1)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_${target} PRIVATE parsers)
endforeach()
