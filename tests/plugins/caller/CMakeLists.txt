vita_add_plugin(NAME test.caller SOURCES caller.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
