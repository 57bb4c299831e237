# example.line_robot: a robot actuator built out of tree against an installed VITA SDK only.
#
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=/opt/vita     # where VITA was installed
#   cmake --build build                                    # -> build/vita-example.line_robot.so
#   /opt/vita/bin/vita plugins example.line_robot --path build
cmake_minimum_required(VERSION 3.20)
project(vita_line_robot VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_package(vita REQUIRED)

vita_add_plugin(NAME example.line_robot SOURCES line_robot.cpp)
