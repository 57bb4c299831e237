vita_add_plugin(NAME utility.recorder SOURCES recorder.cpp)
