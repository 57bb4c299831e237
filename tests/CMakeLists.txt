find_package(Catch2 2.13 REQUIRED)
include(Catch)

# Test fixture plugins: tests/plugins/<name>/CMakeLists.txt, built into their own folder so
# they never mix with the real plugins.
set(VITA_TEST_PLUGIN_DIR ${PROJECT_BINARY_DIR}/test-plugins)
file(GLOB test_plugin_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/plugins/*)
foreach(dir ${test_plugin_dirs})
  if(EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# test_main, and the mutation loop's parts that the fuzz tests of every area share.
add_library(vita_test_main STATIC test_main.cpp support/vita_test/fuzz.cpp)
string(JOIN " " demo_plugins ${VITA_DEMO_PLUGINS})  # a list would split the definition
target_link_libraries(vita_test_main PUBLIC Catch2::Catch2 vita_core)
target_include_directories(vita_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_definitions(vita_test_main PUBLIC
  VITA_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  VITA_BINARY_DIR="${PROJECT_BINARY_DIR}"
  VITA_TEST_PLUGIN_DIR="${VITA_TEST_PLUGIN_DIR}"
  VITA_PLUGIN_DIR="${VITA_PLUGIN_OUTPUT_DIR}"
  VITA_EXE="$<TARGET_FILE:vita>"
  VITA_DEMO_PIPELINE="${VITA_DEMO_PIPELINE}"
  VITA_DEMO_PLUGINS="${demo_plugins}")

# A real HTTP server speaking the OpenAI API's wire format (chat completions as JSON or as
# server-sent events, moderations), for the language and speech tests and vita_bench.
add_library(vita_test_fake_openai STATIC support/vita_test/fake_openai_server.cpp)
target_include_directories(vita_test_fake_openai PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_options(vita_test_fake_openai PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_test_fake_openai PUBLIC vita_core)

# One test program per area: tests/<area>/*.cpp -> test_<area>.
# --- tools helper (issue 16 part 1): the areas that test the core alone, with the fixture
# plugins of tests/plugins only (no real plugin, OpenCV, dlib, PocketSphinx or npm package).
set(VITA_CORE_TEST_AREAS bus cli config plugin runtime sdk toml_read tree)
# --- end of the tools helper's block
file(GLOB test_areas LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(area_dir ${test_areas})
  get_filename_component(area ${area_dir} NAME)
  if(NOT IS_DIRECTORY ${area_dir} OR area STREQUAL "plugins" OR area STREQUAL "bench" OR area STREQUAL "fixtures")
    continue()
  endif()
  file(GLOB area_sources CONFIGURE_DEPENDS ${area_dir}/*.cpp)
  if(NOT area_sources)
    continue()
  endif()
  # --- tools helper (issue 16 part 1): the areas that load plugins or run vita-<command> are
  # left out when the plugins are not built (.ci/core-only.sh); the rest run the tools.
  if(NOT VITA_BUILD_PLUGINS AND NOT area IN_LIST VITA_CORE_TEST_AREAS)
    continue()
  endif()
  # --- end of the tools helper's block
  add_executable(test_${area} ${area_sources})
  target_compile_options(test_${area} PRIVATE ${VITA_WARNINGS})
  target_link_libraries(test_${area} PRIVATE vita_test_main vita_test_fake_openai)
  # Tests of the core's own parts (the bus's wire format) include its private headers.
  target_include_directories(test_${area} PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
  add_dependencies(test_${area} vita)
  if(TARGET vita_tools)  # tools helper (issue 16 part 1): `vita face` etc. run vita-face etc.
    add_dependencies(test_${area} vita_tools)
  endif()
  # -w NoTests: a ctest entry that matches no test case fails instead of passing empty (a
  # ';' in a test's name used to split it into two such entries).
  catch_discover_tests(test_${area} WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
    EXTRA_ARGS -w NoTests
    PROPERTIES ENVIRONMENT "VITA_PLUGIN_PATH=")
endforeach()

if(TARGET vita_tools AND TARGET test_cli)  # tools helper (issue 16 part 1): vita help lists them
  target_compile_definitions(test_cli PRIVATE VITA_TOOLS_BUILT)
endif()

# The library below core and plugins is tested on its own too, not only through its readers.
if(TARGET test_toml_read)
  target_link_libraries(test_toml_read PRIVATE vita_toml_read)
endif()

# The full-disk test on a real tmpfs needs root to mount one. CI runs as root, so it runs
# there; elsewhere ctest lists it as skipped (exit 77), never as passed.
if(TARGET test_session)
  add_test(NAME "session records: a real tmpfs that fills up mid-session"
    COMMAND sh -c "[ \"$(id -u)\" = 0 ] || exit 77; exec \"$0\" \"[.tmpfs]\"" $<TARGET_FILE:test_session>
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties("session records: a real tmpfs that fills up mid-session" PROPERTIES
    SKIP_RETURN_CODE 77 ENVIRONMENT "VITA_PLUGIN_PATH=")
endif()

# A libFuzzer harness of the pipeline loader, for runs by hand with Debian's clang
# (libclang-rt-14-dev); CI builds with GCC and runs tests/fuzz's seeded loop instead.
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_executable(fuzz_pipeline_loader fuzz/libfuzzer/pipeline_loader.cpp)
  target_compile_options(fuzz_pipeline_loader PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_pipeline_loader PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_pipeline_loader PRIVATE vita_core)
endif()

if(VITA_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
