# One library per concern, its public headers in include/osteoscale/<module>/;
# dependencies point one way (docs/architecture.md draws the same map):
#   core <- landmarks <- fit (the similarity fit, helical angles, predicted TRE)
#     fit <- crossval <- models (affine, TPS, auto) <- scaling <- opensim (pugixml)
#     fit <- simulation
#     fit <- meshio (assimp; VTK's readers) <- registration (nanoflann: ICP, global alignment,
#       landmark transfer, which also uses models and scaling)
#     meshio, crossval, scaling <- render (VTK, OSMesa, libpng)
#     crossval, scaling, opensim, render <- report (every JSON, CSV, Markdown and HTML)
#     everything <- pipeline (study files and `run`) <- cohort (batch, summary, simulation)
# The fit's solver internals (src/fit/moment_solver.h) are private; crossval includes them
# to solve its folds. Every target has a namespaced alias, osteoscale::<module>, the same
# name it has after find_package(osteoscale).

set(OSTEOSCALE_MODULES "")

function(osteoscale_module name)
  cmake_parse_arguments(M "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(osteoscale_${name} ${M_SOURCES})
  add_library(osteoscale::${name} ALIAS osteoscale_${name})
  set_target_properties(osteoscale_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME osteoscale_${name})
  target_include_directories(osteoscale_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(osteoscale_${name} PUBLIC cxx_std_17)
  # -fno-math-errno: nothing here reads errno, and without it every std::sqrt carries a
  # compare and a branch to the library for negative arguments (on the critical path of
  # a fit's 3 x 3 step and of every leave-one-out fold).
  target_compile_options(osteoscale_${name} PRIVATE
    $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
                                   -fno-math-errno>)
  target_link_libraries(osteoscale_${name} PUBLIC ${M_PUBLIC_DEPS} PRIVATE ${M_PRIVATE_DEPS})
  set(OSTEOSCALE_MODULES ${OSTEOSCALE_MODULES} osteoscale_${name} PARENT_SCOPE)
  # What find_package(osteoscale COMPONENTS ${name}) must find (cmake/install.cmake): the
  # other modules it links, the packages of its targets, and VTK's components. Private
  # dependencies count, since the libraries are static.
  set(internal "")
  set(packages "")
  set(vtk "")
  foreach(dep IN LISTS M_PUBLIC_DEPS M_PRIVATE_DEPS)
    if(dep MATCHES "^osteoscale::(.+)$")
      list(APPEND internal ${CMAKE_MATCH_1})
    elseif(dep MATCHES "^VTK::(.+)$")
      list(APPEND vtk ${CMAKE_MATCH_1})
    elseif(dep MATCHES "^([A-Za-z0-9_]+)::")
      list(APPEND packages ${CMAKE_MATCH_1})
    endif()
  endforeach()
  list(REMOVE_DUPLICATES packages)
  set_property(GLOBAL PROPERTY OSTEOSCALE_INTERNAL_${name} ${internal})
  set_property(GLOBAL PROPERTY OSTEOSCALE_PACKAGES_${name} ${packages})
  set_property(GLOBAL PROPERTY OSTEOSCALE_VTK_${name} ${vtk})
endfunction()

include(GNUInstallDirs)

osteoscale_module(core
  SOURCES src/core/error.cpp src/core/atomic_file.cpp src/core/units.cpp src/core/text_fields.cpp src/core/version.cpp src/core/statistics.cpp src/core/warning.cpp
  PRIVATE_DEPS fmt::fmt)
# The version every output records: the project's, and the source's git describe when
# there is one (read at configure time).
execute_process(COMMAND git describe --always --dirty WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE OSTEOSCALE_GIT_DESCRIBE OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE git_rc)
if(NOT git_rc EQUAL 0)
  set(OSTEOSCALE_GIT_DESCRIBE "")
endif()
set_source_files_properties(src/core/version.cpp PROPERTIES COMPILE_DEFINITIONS
  "OSTEOSCALE_VERSION=\"${PROJECT_VERSION}\";OSTEOSCALE_GIT_DESCRIBE=\"${OSTEOSCALE_GIT_DESCRIBE}\"")

osteoscale_module(landmarks
  SOURCES src/landmarks/landmark_set.cpp src/landmarks/csv_fields.cpp src/landmarks/csv.cpp
          src/landmarks/slicer_json.cpp src/landmarks/slicer_fcsv.cpp src/landmarks/meshlab_pp.cpp
          src/landmarks/formats.cpp src/landmarks/matching.cpp
  PUBLIC_DEPS osteoscale::core Eigen3::Eigen
  PRIVATE_DEPS fmt::fmt nlohmann_json::nlohmann_json pugixml::pugixml Threads::Threads)

osteoscale_module(fit
  SOURCES src/fit/moments.cpp src/fit/quaternion_solver.cpp src/fit/similarity_fit.cpp src/fit/helical.cpp
          src/fit/error_prediction.cpp src/fit/surface_error_evaluation.cpp
  PUBLIC_DEPS osteoscale::landmarks Eigen3::Eigen
  PRIVATE_DEPS fmt::fmt)

# Leave-one-out solves each fold from downdated moments with the fit's private solver
# (src/fit/moment_solver.h).
osteoscale_module(crossval
  SOURCES src/crossval/leave_one_out.cpp
  PUBLIC_DEPS osteoscale::fit
  PRIVATE_DEPS fmt::fmt)
target_include_directories(osteoscale_crossval PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)

# The models of the specimen -> subject map beyond the similarity: affine, thin-plate
# splines, and the choice among them by leave-one-out (docs/models.md).
osteoscale_module(models
  SOURCES src/models/point_model.cpp src/models/linear_smoothers.cpp src/models/model_selection.cpp
  PUBLIC_DEPS osteoscale::crossval
  PRIVATE_DEPS fmt::fmt Threads::Threads)
# OpenMP's simd pragma only (no runtime): the spline's kernel sum is a reduction the
# compiler may then spread over vector lanes.
target_compile_options(osteoscale_models PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-fopenmp-simd>)

osteoscale_module(scaling
  SOURCES src/scaling/atlas_csv.cpp src/scaling/scale_atlas.cpp
  PUBLIC_DEPS osteoscale::models
  PRIVATE_DEPS fmt::fmt)

# OpenSim models as atlases and the scaled model: pugixml for the element tree.
osteoscale_module(opensim
  SOURCES src/opensim/osim_model.cpp src/opensim/osim_functions.cpp src/opensim/osim_fitted_model.cpp
          src/opensim/osim_xml.cpp src/opensim/osim_mechanics.cpp src/opensim/osim_kinematics.cpp
          src/opensim/osim_scale_tool.cpp src/opensim/osim_wrapping.cpp
  PUBLIC_DEPS osteoscale::scaling
  PRIVATE_DEPS fmt::fmt pugixml::pugixml)

osteoscale_module(simulation
  SOURCES src/simulation/attitude.cpp
  PUBLIC_DEPS osteoscale::fit
  PRIVATE_DEPS fmt::fmt Threads::Threads)

# The report's interactive 3D view (docs/report-viewer.md): esbuild bundles
# src/report/viewer/viewer.js with three.js, both pinned in third_party/three and installed
# there by scripts/install-deps.sh (npm ci), into one script that the library embeds and
# every report.html inlines.
set(OSTEOSCALE_THREE_DIR ${PROJECT_SOURCE_DIR}/third_party/three)
set(OSTEOSCALE_ESBUILD ${OSTEOSCALE_THREE_DIR}/node_modules/.bin/esbuild)
if(NOT EXISTS ${OSTEOSCALE_ESBUILD} OR NOT EXISTS ${OSTEOSCALE_THREE_DIR}/node_modules/three/package.json)
  message(FATAL_ERROR "third_party/three/node_modules is missing: run scripts/install-deps.sh (it runs npm ci there)")
endif()
set(viewer_bundle ${CMAKE_CURRENT_BINARY_DIR}/report_viewer/viewer.bundle.js)
set(viewer_source ${CMAKE_CURRENT_BINARY_DIR}/report_viewer/viewer_script.cpp)
add_custom_command(OUTPUT ${viewer_bundle}
  COMMAND ${CMAKE_COMMAND} -E env NODE_PATH=${OSTEOSCALE_THREE_DIR}/node_modules
          ${OSTEOSCALE_ESBUILD} ${CMAKE_CURRENT_SOURCE_DIR}/src/report/viewer/viewer.js --bundle --minify
          --format=iife --target=es2020 --legal-comments=eof --log-level=warning --outfile=${viewer_bundle}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/report/viewer/viewer.js ${OSTEOSCALE_THREE_DIR}/package-lock.json
  COMMENT "Bundling the report's 3D viewer with three.js")
add_custom_command(OUTPUT ${viewer_source}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${viewer_bundle} -DOUTPUT=${viewer_source} -DNAME=viewerScript
          -DNAMESPACE=osteoscale::report_detail -P ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
  DEPENDS ${viewer_bundle} ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake)

osteoscale_module(report
  SOURCES src/report/fit_json.cpp src/report/json_format.cpp src/report/fit_summary.cpp src/report/crossval_report.cpp
          src/report/scaled_atlas_report.cpp src/report/study_report.cpp src/report/viewer_html.cpp src/report/viewer_scene.cpp
          src/report/model_report.cpp src/report/surface_report.cpp src/report/run_record.cpp
          src/report/opensim_report.cpp src/report/mesh_report.cpp src/report/transfer_report.cpp
          src/report/warning_json.cpp
          ${viewer_source}
  PUBLIC_DEPS osteoscale::crossval osteoscale::scaling osteoscale::opensim osteoscale::render osteoscale::registration osteoscale::meshio
  PRIVATE_DEPS fmt::fmt nlohmann_json::nlohmann_json)

osteoscale_module(meshio
  SOURCES src/meshio/mesh_geometry.cpp src/meshio/mesh_io.cpp src/meshio/mesh_assimp.cpp src/meshio/mesh_vtk.cpp
          src/meshio/landmark_rules.cpp src/meshio/surface_index.cpp
  PUBLIC_DEPS osteoscale::fit
  PRIVATE_DEPS fmt::fmt tomlplusplus::tomlplusplus pugixml::pugixml Threads::Threads assimp::assimp VTK::CommonCore VTK::CommonDataModel VTK::CommonExecutionModel VTK::IOXML VTK::IOGeometry
               VTK::FiltersCore)
vtk_module_autoinit(TARGETS osteoscale_meshio MODULES VTK::CommonCore VTK::IOXML VTK::IOGeometry VTK::FiltersCore)

# Surface refinement of a fit: ICP on the meshes, nanoflann's KD-tree for closest points.
osteoscale_module(registration
  SOURCES src/registration/surface_refinement.cpp src/registration/nearest_surface.cpp src/registration/surface_error.cpp
          src/registration/global_alignment.cpp src/registration/shells.cpp src/registration/landmark_transfer.cpp
  PUBLIC_DEPS osteoscale::meshio osteoscale::fit osteoscale::models osteoscale::scaling
  PRIVATE_DEPS fmt::fmt nanoflann::nanoflann Threads::Threads)

# OSMesa comes first so that direct gl* calls bind to it (see osmesa_context.cpp).
osteoscale_module(render
  SOURCES src/render/osmesa_context.cpp src/render/png_output.cpp src/render/render_scene.cpp src/render/bar_chart.cpp
          src/render/summary_scenes.cpp
  PUBLIC_DEPS osteoscale::meshio osteoscale::crossval osteoscale::scaling
  PRIVATE_DEPS ${OSMESA_LIBRARY} fmt::fmt PNG::PNG VTK::CommonCore VTK::CommonDataModel VTK::RenderingCore VTK::RenderingOpenGL2
               VTK::RenderingFreeType VTK::RenderingAnnotation VTK::FiltersSources VTK::FiltersCore VTK::IOImage VTK::ChartsCore
               VTK::ViewsContext2D VTK::RenderingContextOpenGL2 VTK::RenderingContext2D VTK::InteractionStyle)
target_include_directories(osteoscale_render PRIVATE ${OSMESA_INCLUDE_DIR})
vtk_module_autoinit(TARGETS osteoscale_render MODULES VTK::RenderingOpenGL2 VTK::RenderingFreeType
                    VTK::RenderingContextOpenGL2 VTK::InteractionStyle)

# The study pipeline: the one module that depends on every other.
osteoscale_module(pipeline
  SOURCES src/pipeline/study.cpp src/pipeline/pipeline.cpp src/pipeline/folder_swap.cpp src/pipeline/exports.cpp
          src/pipeline/fit_bone.cpp src/pipeline/provenance.cpp src/pipeline/study_computation.cpp
  PUBLIC_DEPS osteoscale::report osteoscale::render osteoscale::meshio osteoscale::crossval osteoscale::scaling
              osteoscale::opensim osteoscale::registration
  PRIVATE_DEPS fmt::fmt nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus OpenSSL::Crypto Threads::Threads)

# Cohorts: `batch` runs a study template over a manifest, one `run` per subject; the
# cohort summary; and `simulate cohort`, a cohort with a known truth (docs/batch.md).
osteoscale_module(cohort
  SOURCES src/cohort/batch.cpp src/cohort/cohort_summary.cpp src/cohort/cohort_simulation.cpp
  PUBLIC_DEPS osteoscale::pipeline
  PRIVATE_DEPS fmt::fmt nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus Threads::Threads)

# The clang sanitizer build also links the libFuzzer targets (fuzz/): the modules that hold
# the parsers of user files carry libFuzzer's coverage instrumentation, which guides the
# fuzzers through them. The numeric modules do not: the fuzzers still run through them, and
# the instrumentation of every comparison slowed their tests under the sanitizers (with -O2
# for -O1 as well, the two slowest went from 248 s and 206 s to 105 s and 97 s;
# docs/performance.md, "CI").
if(OSTEOSCALE_BUILD_FUZZ)
  foreach(module IN ITEMS core landmarks scaling opensim report pipeline)
    target_compile_options(osteoscale_${module} PRIVATE -fsanitize=fuzzer-no-link)
  endforeach()
endif()

set(OSTEOSCALE_MODULES ${OSTEOSCALE_MODULES} PARENT_SCOPE)

# The library's internal headers, src/<module>/*.h, shared between modules but never
# installed: the JSON documents as nlohmann::json values (src/report/json_documents.h) and
# the strict JSON reader (src/core/json_input.h), so that no public header includes
# nlohmann (docs/architecture.md, "Public headers").
foreach(module IN ITEMS landmarks report pipeline cohort)
  target_include_directories(osteoscale_${module} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
endforeach()
