vita_add_plugin(NAME actuator.console SOURCES console.cpp)
