vita_add_plugin(NAME utility.speech_stream SOURCES speech_stream.cpp)
