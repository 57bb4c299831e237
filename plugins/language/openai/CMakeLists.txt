vita_add_plugin(NAME language.openai SOURCES openai_language.cpp LIBRARIES vita_openai vita_exercise)
