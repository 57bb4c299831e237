vita_add_plugin(NAME test.throws_configure SOURCES throws_configure.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
