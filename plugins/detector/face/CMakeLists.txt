vita_add_plugin(NAME detector.face SOURCES face.cpp LIBRARIES vita_vision)
