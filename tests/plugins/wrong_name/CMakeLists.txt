vita_add_plugin(NAME test.wrong_name SOURCES wrong_name.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
