cmake_minimum_required(VERSION 3.21)
project(osteoscale
  VERSION 0.1.0
  DESCRIPTION "Osteometric scaling: least-squares similarity fits (Challis 1995) for muscle atlases"
  LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Tests and install rules only when osteoscale is the top-level project (as fmt and CLI11 do).
option(OSTEOSCALE_BUILD_TESTS "Build the tests" ${PROJECT_IS_TOP_LEVEL})
option(OSTEOSCALE_BUILD_APP "Build the osteoscale command-line tool" ON)
option(OSTEOSCALE_INSTALL "Generate install rules" ${PROJECT_IS_TOP_LEVEL})
option(OSTEOSCALE_BUILD_BENCH "Build the benchmarks (bench/)" ${PROJECT_IS_TOP_LEVEL})
option(OSTEOSCALE_BUILD_PYTHON "Build the Python module (pybind11; app/python)" ON)
# The parsers' libFuzzer targets (fuzz/), for the clang sanitizer build of scripts/sanitize.sh.
option(OSTEOSCALE_BUILD_FUZZ "Build the libFuzzer targets (clang with -fsanitize=fuzzer-no-link)" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3.9 REQUIRED)
find_package(pugixml REQUIRED)
find_package(tomlplusplus 3 REQUIRED)
find_package(assimp REQUIRED)
find_package(nanoflann REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)  # SHA-256 of run.json's inputs and outputs
# Debian's VTK package config needs MPI's C target before it will load (its VTK::mpi
# link interface names MPI::MPI_C), hence the C language above.
find_package(MPI REQUIRED COMPONENTS C)
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonDataModel CommonExecutionModel IOXML IOGeometry FiltersCore
  FiltersGeneral
  FiltersSources IOImage RenderingCore RenderingOpenGL2 RenderingFreeType RenderingAnnotation InteractionStyle ChartsCore ViewsContext2D
  RenderingContextOpenGL2 RenderingContext2D)
find_library(OSMESA_LIBRARY OSMesa REQUIRED)
find_package(PNG REQUIRED)  # the images' encoding (render), with the filter chosen
find_path(OSMESA_INCLUDE_DIR GL/osmesa.h REQUIRED)

add_subdirectory(lib)

if(OSTEOSCALE_BUILD_APP)
  find_package(CLI11 REQUIRED)
  add_subdirectory(app)
endif()

if(OSTEOSCALE_BUILD_PYTHON)
  # Debian's python3, for which Debian's pybind11 and numpy are installed, unless told
  # otherwise: an interpreter earlier on PATH (a pyenv, a venv) may have neither.
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  add_subdirectory(app/python)
endif()

if(OSTEOSCALE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(OSTEOSCALE_BUILD_FUZZ)
  # Built on request (the fuzz_targets target, scripts/fuzz.sh), not by the suite's build.
  add_subdirectory(fuzz EXCLUDE_FROM_ALL)
endif()

if(OSTEOSCALE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

if(OSTEOSCALE_INSTALL)
  include(cmake/install.cmake)
endif()
