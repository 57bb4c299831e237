find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
vita_add_plugin(NAME sensor.image_sequence SOURCES image_sequence.cpp LIBRARIES ${OpenCV_LIBS} vita_vision_frames)
target_include_directories(${VITA_LAST_PLUGIN_TARGET} SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
