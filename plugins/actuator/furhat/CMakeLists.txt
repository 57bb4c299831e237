vita_add_plugin(NAME actuator.furhat SOURCES furhat.cpp LIBRARIES vita_robot_http)
