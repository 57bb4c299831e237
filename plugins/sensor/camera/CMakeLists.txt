find_package(OpenCV REQUIRED COMPONENTS core imgproc videoio)
vita_add_plugin(NAME sensor.camera SOURCES camera.cpp LIBRARIES ${OpenCV_LIBS} vita_vision_frames Threads::Threads)
target_include_directories(${VITA_LAST_PLUGIN_TARGET} SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
