find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable per area. COST (seconds, roughly) starts a slow executable's tests
# first: on a fresh clone ctest has no timings of its own, and the slowest tests, last in
# the list, would otherwise run alone at the end while the other core waits.
function(osteoscale_test name)
  cmake_parse_arguments(T "" "COST" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} Eigen3::Eigen GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    OSTEOSCALE_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
    OSTEOSCALE_SPECIMENS="${PROJECT_SOURCE_DIR}/specimens")
  if(NOT T_COST)
    set(T_COST 0)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 30 PROPERTIES COST ${T_COST})
endfunction()

osteoscale_test(fit_tests SOURCES fit_test.cpp helical_test.cpp fast_path_test.cpp LIBS osteoscale::fit)
# The fast-path tests hold the quaternion solver to the SVD through the fit module's
# private seam (src/fit/moment_solver.h).
target_include_directories(fit_tests PRIVATE ${PROJECT_SOURCE_DIR}/lib/src/fit)
osteoscale_test(crossval_tests SOURCES crossval_test.cpp LIBS osteoscale::report fmt::fmt nlohmann_json::nlohmann_json)
osteoscale_test(landmarks_tests SOURCES landmarks_csv_test.cpp landmark_formats_test.cpp LIBS osteoscale::landmarks)
osteoscale_test(meshio_tests SOURCES meshio_test.cpp LIBS osteoscale::meshio)
osteoscale_test(specimens_tests SOURCES specimens_test.cpp LIBS osteoscale::meshio osteoscale::crossval)
osteoscale_test(render_tests SOURCES render_test.cpp LIBS osteoscale::render)
osteoscale_test(scaling_tests SOURCES scaling_test.cpp LIBS osteoscale::report GTest::gmock nlohmann_json::nlohmann_json)
osteoscale_test(models_tests SOURCES models_test.cpp LIBS osteoscale::report nlohmann_json::nlohmann_json)
osteoscale_test(study_tests SOURCES study_test.cpp LIBS osteoscale::pipeline fmt::fmt GTest::gmock nlohmann_json::nlohmann_json)
# The JSON documents are checked as nlohmann::json values through the library's internal
# headers (src/report/json_documents.h; no public header includes nlohmann).
foreach(test IN ITEMS crossval_tests scaling_tests models_tests study_tests)
  target_include_directories(${test} PRIVATE ${PROJECT_SOURCE_DIR}/lib/src)
endforeach()
osteoscale_test(simulation_tests SOURCES simulation_test.cpp LIBS osteoscale::simulation)
osteoscale_test(core_tests SOURCES core_test.cpp LIBS osteoscale::core)
# The warning codes' list in docs/warnings.md is held to the library's catalogue.
target_compile_definitions(core_tests PRIVATE OSTEOSCALE_DOCS="${PROJECT_SOURCE_DIR}/docs")
osteoscale_test(opensim_tests SOURCES opensim_test.cpp LIBS osteoscale::opensim pugixml::pugixml)
osteoscale_test(scale_tool_tests SOURCES scale_tool_test.cpp wrapping_test.cpp LIBS osteoscale::opensim pugixml::pugixml fmt::fmt)
osteoscale_test(registration_tests SOURCES registration_test.cpp LIBS osteoscale::registration nanoflann::nanoflann)
# The exact closest points are held to the brute force through the module's private
# header (src/registration/nearest_surface.h).
target_include_directories(registration_tests PRIVATE ${PROJECT_SOURCE_DIR}/lib/src/registration)
# meshio's STL weld is tested against VTK's own merging, through the private seam
# (src/meshio/mesh_formats.h).
target_include_directories(meshio_tests PRIVATE ${PROJECT_SOURCE_DIR}/lib/src/meshio)

if(TARGET osteoscale)
  osteoscale_test(cli_tests SOURCES cli_fit_test.cpp cli_crossval_test.cpp cli_mesh_test.cpp cli_run_test.cpp cli_batch_test.cpp cli_model_test.cpp corpus_test.cpp LIBS nlohmann_json::nlohmann_json)
  target_compile_definitions(cli_tests PRIVATE
    OSTEOSCALE_EXE="$<TARGET_FILE:osteoscale>" OSTEOSCALE_VERSION="${PROJECT_VERSION}")
  add_dependencies(cli_tests osteoscale)
endif()

# The report's 3D view in a real browser (tests/browser/view_reports.mjs): the bundled
# studies are run into browser-reports/, then every report.html is opened in Debian's
# Chromium, headless, with WebGL through SwiftShader. browser-viewer.png is the README's
# screenshot of the report in a browser (renders/report_viewer.png).
if(TARGET osteoscale)
  find_program(OSTEOSCALE_NODE node REQUIRED)
  set(browser_reports ${CMAKE_CURRENT_BINARY_DIR}/browser-reports)
  # [a-z]*: not the dot-named variants that study_test.cpp writes there for a moment.
  file(GLOB bundled_studies ${PROJECT_SOURCE_DIR}/specimens/studies/[a-z]*.toml)
  set(report_files "")
  foreach(study IN LISTS bundled_studies)
    get_filename_component(stem ${study} NAME_WE)
    add_test(NAME browser_report_${stem} COMMAND osteoscale run ${study} --output ${browser_reports}/${stem})
    set_tests_properties(browser_report_${stem} PROPERTIES FIXTURES_SETUP bundled_study_outputs TIMEOUT 600)
    list(APPEND report_files ${browser_reports}/${stem}/report.html)
  endforeach()
  add_test(NAME browser_viewer
    COMMAND ${OSTEOSCALE_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/browser/view_reports.mjs
            --screenshot ${CMAKE_CURRENT_BINARY_DIR}/browser-viewer.png ${report_files})
  set_tests_properties(browser_viewer PROPERTIES FIXTURES_REQUIRED bundled_study_outputs TIMEOUT 300)
endif()

# OpenSim 4.6 itself as the oracle (tests/opensim; docs/opensim.md, "Checked by OpenSim
# itself"), in its own environment, .venv-opensim, which scripts/install-deps.sh makes
# (scripts/install-opensim.sh): every model the bundled studies and `scale` write is loaded,
# measured in eight poses against `model lengths`, and scaled by OpenSim's own Scale Tool
# against `scale`. Each file is a test of its own, so that ctest runs them side by side.
if(TARGET osteoscale)
  set(OSTEOSCALE_OPENSIM_PYTHON ${PROJECT_SOURCE_DIR}/.venv-opensim/bin/python)
  if(NOT EXISTS ${OSTEOSCALE_OPENSIM_PYTHON})
    message(FATAL_ERROR ".venv-opensim/bin/python is missing: run scripts/install-deps.sh, which installs OpenSim 4.6 there")
  endif()
  foreach(check IN ITEMS written_models scale_tool_live simulation wrapping)
    add_test(NAME opensim_${check}
      COMMAND ${OSTEOSCALE_OPENSIM_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/opensim/test_${check}.py)
    set_tests_properties(opensim_${check} PROPERTIES TIMEOUT 900 ENVIRONMENT
      "OSTEOSCALE_EXE=$<TARGET_FILE:osteoscale>;OSTEOSCALE_SPECIMENS=${PROJECT_SOURCE_DIR}/specimens;OSTEOSCALE_STUDY_OUTPUTS=${browser_reports}")
  endforeach()
  set_tests_properties(opensim_written_models opensim_simulation PROPERTIES FIXTURES_REQUIRED bundled_study_outputs)
endif()

# workflows/Snakefile against `osteoscale batch` on a simulated cohort (Debian's snakemake,
# which scripts/install-deps.sh installs).
if(TARGET osteoscale)
  find_program(OSTEOSCALE_SNAKEMAKE snakemake REQUIRED)
  add_test(NAME snakemake_equivalence
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/workflow/snakemake_equivalence.sh $<TARGET_FILE:osteoscale>
            ${PROJECT_SOURCE_DIR}/specimens ${PROJECT_SOURCE_DIR}/workflows/Snakefile ${CMAKE_CURRENT_BINARY_DIR}/snakemake-check)
  set_tests_properties(snakemake_equivalence PROPERTIES TIMEOUT 300)
  # workflows/slurm/batch-array.sbatch on a one-node Slurm that the script starts (skipped,
  # exit 77, where slurm-wlm or munge is not installed; scripts/install-deps.sh installs them).
  add_test(NAME slurm_job_array
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/workflow/slurm_job_array.sh $<TARGET_FILE:osteoscale>
            ${PROJECT_SOURCE_DIR}/specimens ${PROJECT_SOURCE_DIR}/workflows/slurm/batch-array.sbatch
            ${CMAKE_CURRENT_BINARY_DIR}/slurm-check)
  set_tests_properties(slurm_job_array PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()

# The Python module's tests (pytest), through ctest, so that the README's test command
# runs them with the C++ ones.
if(TARGET _osteoscale AND TARGET osteoscale)
  add_test(NAME python_tests COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python_tests PROPERTIES TIMEOUT 900 ENVIRONMENT
    "PYTHONPATH=${PROJECT_BINARY_DIR}/python;OSTEOSCALE_SPECIMENS=${PROJECT_SOURCE_DIR}/specimens;OSTEOSCALE_EXE=$<TARGET_FILE:osteoscale>")
endif()

# The .osim reference tables are what the independent reader (scripts/, xml.etree alone)
# writes from the bundled models, byte for byte.
if(Python_EXECUTABLE)
foreach(pair IN ITEMS "gait2392-right/gait2392_millard2012muscle.osim=gait2392-right/muscle_attachments.csv"
                      "gait2392-subject01/subject01.osim=gait2392-subject01/muscle_attachments_subject01.csv")
  string(REPLACE "=" ";" pair "${pair}")
  list(GET pair 0 model)
  list(GET pair 1 table)
  get_filename_component(stem ${model} NAME_WE)
  add_test(NAME osim_table_extractor_${stem}
    COMMAND ${CMAKE_COMMAND} -DPYTHON=${Python_EXECUTABLE}
            -DSCRIPT=${PROJECT_SOURCE_DIR}/scripts/extract_osim_attachments.py
            -DMODEL=${PROJECT_SOURCE_DIR}/specimens/${model} -DTABLE=${PROJECT_SOURCE_DIR}/specimens/${table}
            -DOUT=${CMAKE_CURRENT_BINARY_DIR}/${stem}_extracted.csv
            -P ${CMAKE_CURRENT_SOURCE_DIR}/osim_table_extractor.cmake)
endforeach()
endif()

# find_package(osteoscale) works after install: install into a scratch prefix, then
# configure, build and run a small consumer project against it.
if(OSTEOSCALE_INSTALL)
  add_test(NAME install_and_consume
    COMMAND ${CMAKE_COMMAND}
      -DBUILD_DIR=${PROJECT_BINARY_DIR}
      -DCONSUMER_SOURCE=${CMAKE_CURRENT_SOURCE_DIR}/consumer
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer-check
      -DPYTHON=$<$<TARGET_EXISTS:_osteoscale>:${Python_EXECUTABLE}>
      -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check.cmake)
  set_tests_properties(install_and_consume PROPERTIES TIMEOUT 600)
endif()
osteoscale_test(error_calibration_tests SOURCES error_calibration_test.cpp LIBS osteoscale::pipeline fmt::fmt COST 200)
osteoscale_test(landmark_transfer_tests SOURCES landmark_transfer_test.cpp LIBS osteoscale::pipeline nlohmann_json::nlohmann_json
                COST 100)
