vita_add_plugin(NAME moderation.openai SOURCES openai_moderation.cpp LIBRARIES vita_openai)
