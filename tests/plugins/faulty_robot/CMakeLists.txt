vita_add_plugin(NAME test.faulty_robot SOURCES faulty_robot.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
