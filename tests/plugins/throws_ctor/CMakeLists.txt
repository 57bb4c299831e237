vita_add_plugin(NAME test.throws_ctor SOURCES throws_ctor.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
