vita_add_plugin(NAME test.wrong_name SOURCES wrong_name.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
# test_plugin is defined after this folder; the check runs once tests/ is fully read.
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR}/tests CALL cmake_language EVAL CODE
  "if(TARGET test_plugin)
 add_dependencies(test_plugin vita_plugin_test_wrong_name)
endif()")
