vita_add_plugin(NAME actuator.misty SOURCES misty.cpp event_socket.cpp LIBRARIES vita_robot_http Boost::headers Threads::Threads)
