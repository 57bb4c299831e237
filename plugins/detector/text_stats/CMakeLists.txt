vita_add_plugin(NAME detector.text_stats SOURCES text_stats.cpp)
