vita_add_plugin(NAME policy.scripted SOURCES scripted_policy.cpp)
