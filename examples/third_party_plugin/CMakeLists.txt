# An out-of-tree VITA plugin: builds against an installed VITA SDK only.
#
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=/opt/vita     # where VITA was installed
#   cmake --build build
#   vita plugins --path build                              # lists example.word_counter
cmake_minimum_required(VERSION 3.20)
project(vita_word_counter VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_package(vita REQUIRED)

vita_add_plugin(NAME example.word_counter SOURCES word_counter.cpp)
