# ctest script: install osteoscale into a scratch prefix, then build and run the consumer.
file(REMOVE_RECURSE ${WORK_DIR})
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()
run(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${WORK_DIR}/prefix)
# The installed API needs no JSON library: no public header includes nlohmann, and none
# of the library's internal headers (lib/src) is installed (docs/architecture.md).
file(GLOB_RECURSE installed_headers ${WORK_DIR}/prefix/include/osteoscale/*.h)
list(LENGTH installed_headers header_count)
if(header_count LESS 20)
  message(FATAL_ERROR "only ${header_count} public headers were installed")
endif()
foreach(header IN LISTS installed_headers)
  file(STRINGS ${header} json_lines REGEX "nlohmann|json_documents\\.h|json_input\\.h")
  if(json_lines)
    message(FATAL_ERROR "${header} includes or names nlohmann or an internal JSON header: ${json_lines}")
  endif()
endforeach()
# The Python module went into the prefix's site-packages, and imports from there.
if(PYTHON)
  file(GLOB site ${WORK_DIR}/prefix/lib/python3.*/dist-packages)
  run(${CMAKE_COMMAND} -E env PYTHONPATH=${site} ${PYTHON} -c
      "import osteoscale, numpy; f = osteoscale.fit(numpy.eye(4, 3) * 10, numpy.eye(4, 3) * 20); assert abs(f.scale - 2) < 1e-12")
endif()
# VTK, MPI and assimp hidden, as on a machine without them.
run(${CMAKE_COMMAND} -S ${CONSUMER_SOURCE} -B ${WORK_DIR}/build -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_DISABLE_FIND_PACKAGE_VTK=ON -DCMAKE_DISABLE_FIND_PACKAGE_MPI=ON
    -DCMAKE_DISABLE_FIND_PACKAGE_assimp=ON)
run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)
run(${WORK_DIR}/build/consumer)
# And the whole package still loads for a consumer that wants every module.
file(WRITE ${WORK_DIR}/all/CMakeLists.txt "cmake_minimum_required(VERSION 3.21)\nproject(all LANGUAGES CXX)\n"
     "find_package(osteoscale 0.1 REQUIRED)\nif(NOT TARGET osteoscale::pipeline OR NOT TARGET osteoscale::render)\n"
     "  message(FATAL_ERROR \"not every module was loaded\")\nendif()\n")
run(${CMAKE_COMMAND} -S ${WORK_DIR}/all -B ${WORK_DIR}/all/build -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix)
