vita_add_plugin(NAME detector.face_landmarks SOURCES face_landmarks.cpp LIBRARIES vita_vision)
