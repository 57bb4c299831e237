# Bypasses vita_add_plugin: this is an ordinary shared library that merely has a plugin's
# file name, and it must not link the SDK.
add_library(vita_test_no_entry MODULE no_entry.cpp)
set_target_properties(vita_test_no_entry PROPERTIES
  PREFIX "" OUTPUT_NAME "vita-test.no_entry"
  LIBRARY_OUTPUT_DIRECTORY ${VITA_TEST_PLUGIN_DIR})
target_compile_options(vita_test_no_entry PRIVATE ${VITA_WARNINGS})
