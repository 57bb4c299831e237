# An out-of-tree VITA plugin: builds against an installed VITA SDK only.
#
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=/opt/vita     # where VITA was installed
#   cmake --build build
#   vita plugins --path build                              # lists example.word_counter
#   ctest --test-dir build                                 # its unit test (with Catch2 2)
cmake_minimum_required(VERSION 3.20)
project(vita_word_counter VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_package(vita REQUIRED)

vita_add_plugin(NAME example.word_counter SOURCES plugin.cpp)

# The unit test: the node driven through the SDK's test kit (vita::testing), with Catch2 2.
find_package(Catch2 2.13 QUIET)
if(Catch2_FOUND)
  enable_testing()
  add_executable(word_counter_test test_word_counter.cpp)
  target_link_libraries(word_counter_test PRIVATE vita::testing Catch2::Catch2)
  add_test(NAME word_counter_test COMMAND word_counter_test)
else()
  message(STATUS "Catch2 2 not found: word_counter_test is not built")
endif()
