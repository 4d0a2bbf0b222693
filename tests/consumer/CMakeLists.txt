# A project outside the osteoscale tree that uses the installed package's fit alone. The
# check configures it with VTK, MPI and assimp hidden (check.cmake), as on a machine
# without them: osteoscale::fit must not need them.
cmake_minimum_required(VERSION 3.21)
project(osteoscale_consumer LANGUAGES CXX)
find_package(osteoscale 0.1 REQUIRED COMPONENTS fit)
if(TARGET osteoscale::render OR TARGET osteoscale::meshio)
  message(FATAL_ERROR "find_package(osteoscale COMPONENTS fit) loaded modules it does not need")
endif()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE osteoscale::fit)
