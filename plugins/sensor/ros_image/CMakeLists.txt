vita_add_plugin(NAME sensor.ros_image SOURCES ros_image.cpp image_link.cpp LIBRARIES vita_ros Threads::Threads)
# ROS 1 message headers need C++17 (image_link.hpp says why); the node itself is C++20.
set_source_files_properties(image_link.cpp PROPERTIES COMPILE_OPTIONS -std=gnu++17)
