vita_add_plugin(NAME test.pinger SOURCES pinger.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
