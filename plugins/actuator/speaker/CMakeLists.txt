vita_add_plugin(NAME actuator.speaker SOURCES speaker.cpp LIBRARIES vita_audio)
