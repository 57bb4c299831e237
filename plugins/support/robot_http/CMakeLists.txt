# vita_robot_http: what the actuators of robots with an HTTP API (actuator.misty,
# actuator.furhat) share: URL parsing, the settings of their HTTP client (vita_http), and one
# line's playback events, spoken report, barge-in and failure handling, and HTTP calls on a
# thread of their own (so that a node hears `control` while the robot speaks). A static library, linked into each plugin, so the
# plugins stay single self-contained .so files.
find_package(Threads REQUIRED)

add_library(vita_robot_http STATIC src/url.cpp src/robot_line.cpp src/async_call.cpp src/speaking_robot.cpp)
target_include_directories(vita_robot_http PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(vita_robot_http PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_robot_http PUBLIC vita::sdk vita_http nlohmann_json::nlohmann_json Threads::Threads)
# Both plugins carry a copy; hidden symbols keep the copies from interposing on each other
# when the host loads both libraries into one process.
set_target_properties(vita_robot_http PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
