# The eGeMAPS descriptors and summaries are vita_speech (plugins/support/speech).
vita_add_plugin(NAME detector.speech_features SOURCES speech_features.cpp LIBRARIES vita_speech vita_audio)
