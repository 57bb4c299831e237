vita_add_plugin(NAME detector.vad SOURCES vad.cpp LIBRARIES vita_audio)
