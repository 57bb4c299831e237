# The estimator and the OpenFace CSV reader are vita_face_action (plugins/support/face_action).
vita_add_plugin(NAME detector.face_action SOURCES face_action.cpp LIBRARIES vita_face_action)
