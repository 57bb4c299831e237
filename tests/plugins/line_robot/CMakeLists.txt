# examples/robot_actuator's robot, built in the tree too, so that tests/robots runs it in the
# swap test without an install (tests/install builds the same source against an install).
vita_add_plugin(NAME example.line_robot SOURCES ${PROJECT_SOURCE_DIR}/examples/robot_actuator/line_robot.cpp
                OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
