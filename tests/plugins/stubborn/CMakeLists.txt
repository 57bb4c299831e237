# One node that ignores the stop deadline, built as a test robot of its own and as stand-ins
# for the plugins that vita say and vita transcribe compose their pipelines of (found first
# through VITA_PLUGIN_PATH=<test-plugins>/stand-ins).
vita_add_plugin(NAME test.stubborn SOURCES stubborn.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
target_compile_definitions(${VITA_LAST_PLUGIN_TARGET} PRIVATE STUBBORN_AS_ROBOT)
vita_add_plugin(NAME actuator.speaker TARGET vita_test_stand_in_speaker SOURCES stubborn.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR}/stand-ins NO_INSTALL)
target_compile_definitions(${VITA_LAST_PLUGIN_TARGET} PRIVATE STUBBORN_AS_SPEAKER)
vita_add_plugin(NAME utility.recorder TARGET vita_test_stand_in_recorder SOURCES stubborn.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR}/stand-ins NO_INSTALL)
target_compile_definitions(${VITA_LAST_PLUGIN_TARGET} PRIVATE STUBBORN_AS_RECORDER)
