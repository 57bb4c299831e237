vita_add_plugin(NAME test.typed SOURCES typed.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
# test_config loads these libraries at run time, so building the test must build them too.
# test_config is defined after this folder; the check runs once tests/ is fully read.
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR}/tests CALL cmake_language EVAL CODE
  "if(TARGET test_config)
  foreach(p typed counter sink echo caller leaves wrong_name decided_language chooser)
    if(TARGET vita_plugin_test_\${p})
      add_dependencies(test_config vita_plugin_test_\${p})
    endif()
  endforeach()
endif()")
