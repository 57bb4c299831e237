# actuator.qtrobot: the QTrobot's voice, face and arms over ROS 1.
#
# QTrobot's own service types (qt_robot_interface, qt_gesture_controller) are not in Debian:
# srv/ declares them as the robot does, and Debian's gencpp turns them into C++ headers here
# at build time (no catkin needed). gencpp is Python and needs Debian's modules, so it runs
# under /usr/bin/python3, not whatever python3 comes first on PATH.
find_program(VITA_ROS_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
set(VITA_GENCPP /usr/lib/gencpp/gen_cpp.py CACHE FILEPATH "Debian's gencpp script (python3-gencpp)")
set(VITA_GENCPP_TEMPLATES /usr/share/gencpp CACHE PATH "gencpp's templates (python3-gencpp)")

set(qtrobot_gen ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(qtrobot_headers)
file(GLOB qtrobot_srvs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/srv/*/*.srv)
foreach(srv ${qtrobot_srvs})
  get_filename_component(name ${srv} NAME_WE)
  get_filename_component(package_dir ${srv} DIRECTORY)
  get_filename_component(package ${package_dir} NAME)
  set(out ${qtrobot_gen}/${package})
  add_custom_command(
    OUTPUT ${out}/${name}.h ${out}/${name}Request.h ${out}/${name}Response.h
    COMMAND ${VITA_ROS_PYTHON} ${VITA_GENCPP} ${srv} -p ${package} -o ${out} -e ${VITA_GENCPP_TEMPLATES}
    DEPENDS ${srv}
    COMMENT "gencpp: ${package}/${name}.srv"
    VERBATIM)
  list(APPEND qtrobot_headers ${out}/${name}.h)
endforeach()
add_custom_target(vita_qtrobot_srv_headers DEPENDS ${qtrobot_headers})

# The generated headers, for the plugin and for the test that checks their MD5 sums.
add_library(vita_qtrobot_srv INTERFACE)
target_include_directories(vita_qtrobot_srv SYSTEM INTERFACE ${qtrobot_gen})
add_dependencies(vita_qtrobot_srv vita_qtrobot_srv_headers)
target_link_libraries(vita_qtrobot_srv INTERFACE vita_ros)

vita_add_plugin(NAME actuator.qtrobot SOURCES qtrobot.cpp robot_link.cpp LIBRARIES vita_ros vita_qtrobot_srv vita_audio)
# ROS 1 message headers need C++17 (robot_link.hpp says why); the node itself is C++20.
set_source_files_properties(robot_link.cpp PROPERTIES COMPILE_OPTIONS -std=gnu++17)
add_dependencies(${VITA_LAST_PLUGIN_TARGET} vita_qtrobot_srv_headers)
