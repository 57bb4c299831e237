find_package(ALSA REQUIRED)
vita_add_plugin(NAME actuator.speaker SOURCES speaker.cpp LIBRARIES vita_audio ALSA::ALSA)
