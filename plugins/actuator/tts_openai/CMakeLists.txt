vita_add_plugin(NAME actuator.tts_openai SOURCES tts_openai.cpp LIBRARIES vita_audio vita_openai)
