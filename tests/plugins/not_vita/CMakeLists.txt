vita_add_plugin(NAME test.not_vita SOURCES not_vita.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
