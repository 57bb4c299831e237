vita_add_plugin(NAME test.slow_robot SOURCES slow_robot.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
