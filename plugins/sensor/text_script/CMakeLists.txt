vita_add_plugin(NAME sensor.text_script SOURCES text_script.cpp)
