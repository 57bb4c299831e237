vita_add_plugin(NAME test.leaves SOURCES leaves.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
