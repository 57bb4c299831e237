cmake_minimum_required(VERSION 3.20)
project(vita VERSION 0.1.0 DESCRIPTION "Adaptive robotic well-being coaching" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(VITA_BUILD_TESTS "Build the tests" ON)
option(VITA_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(VITA_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VITA_WERROR "Treat warnings as errors" OFF)
# Off: vita_core and `vita` alone, with no plugin, no OpenCV, dlib, PocketSphinx, flite or npm
# package (.ci/core-only.sh builds and tests that way); the tests of areas that need plugins
# are left out.
option(VITA_BUILD_PLUGINS "Build the plugins (and the libraries only they use)" ON)
include(CMakeDependentOption)
cmake_dependent_option(VITA_BUILD_TOOLS "Build the vita-<command> tools of tools/ (they need the plugins)" ON
                       VITA_BUILD_PLUGINS OFF)

include(GNUInstallDirs)

# Build-tree layout mirrors the install layout, so the `vita` binary finds its plugins in
# <exe>/../<libdir>/vita/plugins, a plugin its data in <prefix>/<datadir>/vita/<plugin name>/
# and a pipeline the shipped configs in <prefix>/<datadir>/vita/configs/ in both (Debian's
# multiarch libdir, lib/<triplet>, included).
set(VITA_PLUGIN_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/vita/plugins)
set(VITA_DATA_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/vita)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_BINDIR})
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR})
set(VITA_PLUGIN_OUTPUT_DIR ${PROJECT_BINARY_DIR}/${VITA_PLUGIN_INSTALL_DIR})
set(VITA_DATA_OUTPUT_DIR ${PROJECT_BINARY_DIR}/${VITA_DATA_INSTALL_DIR})
# The host finds these from where it runs and where it loaded a plugin from, so an install
# can be moved as a whole (core/src/plugin/plugin_registry.cpp).
file(RELATIVE_PATH VITA_BIN_TO_PLUGIN_DIR /p/${CMAKE_INSTALL_BINDIR} /p/${VITA_PLUGIN_INSTALL_DIR})
file(RELATIVE_PATH VITA_BIN_TO_DATA_DIR /p/${CMAKE_INSTALL_BINDIR} /p/${VITA_DATA_INSTALL_DIR})
file(RELATIVE_PATH VITA_PLUGIN_TO_DATA_DIR /p/${VITA_PLUGIN_INSTALL_DIR} /p/${VITA_DATA_INSTALL_DIR})
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
set(VITA_CMAKE_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/vita)

set(VITA_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wconversion-null)
if(VITA_WERROR)
  list(APPEND VITA_WARNINGS -Werror)
endif()
if(VITA_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(nlohmann_json 3.10 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(cppzmq REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)

include(cmake/VitaPlugin.cmake)

add_subdirectory(sdk)
add_subdirectory(libs)  # below core and plugins: see docs/architecture.md
add_subdirectory(core)
if(VITA_BUILD_PLUGINS)
  add_subdirectory(plugins)
endif()
if(VITA_BUILD_TOOLS)
  add_subdirectory(tools)  # above the plugins: see docs/architecture.md, Commands
endif()

# The shipped configs go to share/vita/configs, where `include = ["vita:..."]` finds them
# (docs/pipeline-format.md#includes); the build tree gets a copy at the same place, made
# with `vita`. Their relative paths to each other hold in both.
file(GLOB_RECURSE vita_config_files CONFIGURE_DEPENDS RELATIVE ${PROJECT_SOURCE_DIR}/configs
     ${PROJECT_SOURCE_DIR}/configs/*)
set(vita_config_copies)
foreach(file ${vita_config_files})
  set(copy ${VITA_DATA_OUTPUT_DIR}/configs/${file})
  add_custom_command(OUTPUT ${copy}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${PROJECT_SOURCE_DIR}/configs/${file} ${copy}
    DEPENDS ${PROJECT_SOURCE_DIR}/configs/${file})
  list(APPEND vita_config_copies ${copy})
endforeach()
add_custom_target(vita_configs ALL DEPENDS ${vita_config_copies}
                  COMMENT "configs/ to ${VITA_DATA_OUTPUT_DIR}/configs")
add_dependencies(vita vita_configs)
install(DIRECTORY configs/ DESTINATION ${VITA_DATA_INSTALL_DIR}/configs)

# `bash .ci/dev.sh demo` builds this target only: the CLI and the plugins that the demo
# pipeline loads, so that a first run does not wait for every test program and benchmark.
# test_cli checks this list against what the pipeline names, so the two cannot drift apart.
set(VITA_DEMO_PIPELINE configs/pipelines/console.toml)
set(VITA_DEMO_PLUGINS utility.session language.template moderation.local policy.dqn
                      actuator.console sensor.console)
add_custom_target(vita_demo)
add_dependencies(vita_demo vita)
if(VITA_BUILD_PLUGINS)
  foreach(plugin ${VITA_DEMO_PLUGINS})
    string(REPLACE "." "_" plugin_target "vita_plugin_${plugin}")
    add_dependencies(vita_demo ${plugin_target})
  endforeach()
endif()

if(VITA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
