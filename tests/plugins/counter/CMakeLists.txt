vita_add_plugin(NAME test.counter SOURCES counter.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
