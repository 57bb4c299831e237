vita_add_plugin(NAME test.typed SOURCES typed.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
# test_config loads this library at run time, so building the test must build it too.
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR}/tests CALL add_dependencies test_config vita_plugin_test_typed)
