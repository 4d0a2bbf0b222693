# libFuzzer targets for every parser of user files, one executable per parser. They are
# built in the clang sanitizer build (scripts/sanitize.sh, OSTEOSCALE_BUILD_FUZZ=ON), where
# every module library is compiled with -fsanitize=address,undefined, and those holding the
# parsers with libFuzzer's coverage as well (lib/CMakeLists.txt): the fuzzers link the same
# instrumented libraries the sanitizer suite tests, so one build serves both
# (scripts/fuzz.sh runs them).
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "OSTEOSCALE_BUILD_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
endif()

set(fuzz_parsers landmark_csv slicer_json slicer_fcsv meshlab_pp atlas_csv study_toml study_json fit_json osim)
set(fuzz_targets "")
set(index 0)
foreach(parser IN LISTS fuzz_parsers)
  math(EXPR index "${index} + 1")
  add_executable(fuzz_${parser} fuzz_parser.cpp)
  target_compile_definitions(fuzz_${parser} PRIVATE OSTEOSCALE_FUZZ_PARSER=${index})
  target_compile_options(fuzz_${parser} PRIVATE -fsanitize=fuzzer-no-link)
  # libFuzzer's main; --as-needed keeps the rendering libraries the pipeline module could
  # pull in out of a parser's process, where nothing calls them.
  target_link_options(fuzz_${parser} PRIVATE -fsanitize=fuzzer LINKER:--as-needed)
  target_link_libraries(fuzz_${parser} PRIVATE osteoscale::pipeline osteoscale::opensim osteoscale::scaling
                        osteoscale::landmarks)
  list(APPEND fuzz_targets fuzz_${parser})
endforeach()
# scripts/fuzz.sh reads the list of targets from here, so a new parser is named once.
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/targets.txt "${fuzz_parsers}")
add_custom_target(fuzz_targets DEPENDS ${fuzz_targets})
