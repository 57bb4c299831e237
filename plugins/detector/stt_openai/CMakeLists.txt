vita_add_plugin(NAME detector.stt_openai SOURCES stt_openai.cpp LIBRARIES vita_audio vita_openai)
