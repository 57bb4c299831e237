vita_add_plugin(NAME sensor.console SOURCES console_input.cpp)
