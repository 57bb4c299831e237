vita_add_plugin(NAME test.bad_abi SOURCES bad_abi.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
