# vita_ros: the one roscpp node of a vita process (include/vita_ros/node.hpp), for
# actuator.qtrobot and sensor.ros_image. A shared library, installed beside libvita_sdk, because
# roscpp's node is process-wide: a static copy in each plugin would start it once per plugin.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ROSCPP REQUIRED IMPORTED_TARGET roscpp)

add_library(vita_ros SHARED src/node.cpp)
target_include_directories(vita_ros PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vita_ros PUBLIC PkgConfig::ROSCPP)
target_compile_options(vita_ros PRIVATE ${VITA_WARNINGS})
set_target_properties(vita_ros PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
install(TARGETS vita_ros LIBRARY DESTINATION lib)
