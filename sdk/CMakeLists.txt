# libvita_sdk: the only library a plugin links. Headers in include/vita/, and vita/version.hpp
# generated from project(VERSION) into the build tree's include/ (installed beside them).
set(VITA_SDK_GENERATED_INCLUDE ${CMAKE_CURRENT_BINARY_DIR}/include)
configure_file(version.hpp.in ${VITA_SDK_GENERATED_INCLUDE}/vita/version.hpp @ONLY)
add_library(vita_sdk SHARED
  src/contract.cpp
  src/message.cpp
  src/messages.cpp
  src/node.cpp
  src/session_record.cpp)
add_library(vita::sdk ALIAS vita_sdk)
set_target_properties(vita_sdk PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION 0 EXPORT_NAME sdk)
target_include_directories(vita_sdk PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${VITA_SDK_GENERATED_INCLUDE}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(vita_sdk PUBLIC cxx_std_20)
target_compile_options(vita_sdk PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_sdk PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen spdlog::spdlog)

# vita::testing (vita/testing.hpp): a recording Context, the host's parameter check and
# run_node, for a plugin's own tests. A library of its own, not part of libvita_sdk, so that
# nothing of it is loaded into a running host or plugin; static, since only test programs
# link it (position-independent, for a test that is itself a shared library).
add_library(vita_testing STATIC src/testing.cpp)
add_library(vita::testing ALIAS vita_testing)
set_target_properties(vita_testing PROPERTIES EXPORT_NAME testing POSITION_INDEPENDENT_CODE ON)
target_compile_options(vita_testing PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_testing PUBLIC vita_sdk)

install(TARGETS vita_sdk vita_testing EXPORT vitaTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/vita DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${VITA_SDK_GENERATED_INCLUDE}/vita/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vita)

include(CMakePackageConfigHelpers)
install(EXPORT vitaTargets NAMESPACE vita:: DESTINATION ${VITA_CMAKE_INSTALL_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/vitaConfig.cmake.in
  ${PROJECT_BINARY_DIR}/vitaConfig.cmake INSTALL_DESTINATION ${VITA_CMAKE_INSTALL_DIR}
  PATH_VARS CMAKE_INSTALL_INCLUDEDIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/vitaConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES
  ${PROJECT_BINARY_DIR}/vitaConfig.cmake
  ${PROJECT_BINARY_DIR}/vitaConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/VitaPlugin.cmake
  DESTINATION ${VITA_CMAKE_INSTALL_DIR})
