vita_add_plugin(NAME test.chooser SOURCES chooser.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
