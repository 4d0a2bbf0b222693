# A project outside the osteoscale tree that uses the installed package.
cmake_minimum_required(VERSION 3.21)
project(osteoscale_consumer LANGUAGES CXX)
find_package(osteoscale 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE osteoscale::fit osteoscale::report)
