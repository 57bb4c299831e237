vita_add_plugin(NAME test.polling_robot SOURCES polling_robot.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
