vita_add_plugin(NAME sensor.audio_file SOURCES audio_file.cpp LIBRARIES vita_audio)
