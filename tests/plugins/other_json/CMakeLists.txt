# A plugin built as against another nlohmann-json minor version (other_json.cpp): the host
# must refuse it by its build id (tests/plugin/test_plugin_registry.cpp).
vita_add_plugin(NAME test.other_json SOURCES other_json.cpp OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR} NO_INSTALL)
