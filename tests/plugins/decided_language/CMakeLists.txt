vita_add_plugin(NAME test.decided_language SOURCES decided_language.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
