vita_add_plugin(NAME utility.session SOURCES session.cpp LIBRARIES vita_toml_read)
