vita_add_plugin(NAME sensor.microphone SOURCES microphone.cpp LIBRARIES vita_audio)
