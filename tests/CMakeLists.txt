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
target_link_libraries(vita_test_main PUBLIC Catch2::Catch2 vita_core vita::testing)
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
# The areas that test the core alone, with the fixture plugins of tests/plugins only (no real
# plugin, OpenCV, dlib, PocketSphinx or npm package): all a core-only build (.ci/core-only.sh) has.
set(VITA_CORE_TEST_AREAS bus cli config plugin runtime sdk toml_read tree)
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
  if(NOT VITA_BUILD_PLUGINS AND NOT area IN_LIST VITA_CORE_TEST_AREAS)
    continue()
  endif()
  add_executable(test_${area} ${area_sources})
  target_compile_options(test_${area} PRIVATE ${VITA_WARNINGS})
  target_link_libraries(test_${area} PRIVATE vita_test_main vita_test_fake_openai)
  # Tests of the core's own parts (the bus's wire format) include its private headers.
  target_include_directories(test_${area} PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
  add_dependencies(test_${area} vita)
  if(TARGET vita_tools)  # `vita face` etc. run vita-face etc.
    add_dependencies(test_${area} vita_tools)
  endif()
  # -w NoTests: a ctest entry that matches no test case fails instead of passing empty (a
  # ';' in a test's name used to split it into two such entries).
  catch_discover_tests(test_${area} WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
    EXTRA_ARGS -w NoTests
    PROPERTIES ENVIRONMENT "VITA_PLUGIN_PATH=")
endforeach()

# What each test program needs beyond vita_core and the test helpers, now that every plugin
# and support library exists: LIBRARIES it links (support libraries for unit tests of their
# code, OpenCV, dlib), DEFINITIONS it is compiled with, and the PLUGINS (kind.name, fixture
# plugins as test.name) and other TARGETS its tests load at run time, which building the test
# program builds first.
function(vita_test_needs area)
  cmake_parse_arguments(ARG "" "" "LIBRARIES;DEFINITIONS;PLUGINS;TARGETS" ${ARGN})
  if(NOT TARGET test_${area})
    message(FATAL_ERROR "vita_test_needs: no test program test_${area} (no tests/${area}/*.cpp)")
  endif()
  target_link_libraries(test_${area} PRIVATE ${ARG_LIBRARIES})
  target_compile_definitions(test_${area} PRIVATE ${ARG_DEFINITIONS})
  foreach(plugin ${ARG_PLUGINS})
    string(REPLACE "." "_" plugin_target "vita_plugin_${plugin}")
    list(APPEND ARG_TARGETS ${plugin_target})
  endforeach()
  foreach(target ${ARG_TARGETS})
    if(NOT TARGET ${target})
      message(FATAL_ERROR "vita_test_needs(${area}): no target ${target}")
    endif()
    add_dependencies(test_${area} ${target})
  endforeach()
endfunction()

# The real plugins' areas (not in a core-only build).
if(VITA_BUILD_PLUGINS)
set(VITA_DLIB_SHAPE_PREDICTOR /usr/share/dlib/shape_predictor_68_face_landmarks.dat CACHE FILEPATH
    "dlib's 68-point shape predictor (Debian: libdlib-data), for the face_action tests and vita_bench")
# OpenCV reads the demo photos and videos. Its imported targets carry no include folder, so
# vita_test_opencv carries both; found in a function, so OpenCV_LIBS does not leak into bench/.
function(vita_test_find_opencv)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d)
  add_library(vita_test_opencv INTERFACE)
  target_link_libraries(vita_test_opencv INTERFACE opencv_core opencv_imgproc opencv_imgcodecs)
  target_include_directories(vita_test_opencv SYSTEM INTERFACE ${OpenCV_INCLUDE_DIRS})
endfunction()
vita_test_find_opencv()
find_package(dlib REQUIRED)
set(face_api_dir VITA_FACE_API_DIR="${VITA_FACE_API_DIR}")  # face-api's package: demo photos, weights

# Unit tests of a support library link it; pipeline tests name the plugins they load.
vita_test_needs(toml_read LIBRARIES vita_toml_read)  # the library below core and plugins, on its own too
# The QTrobot over ROS 1 (a real roscore, the rospy fake robot); the MD5 test includes the
# generated service headers, which ROS 1 compiles as C++17 only (actuator.qtrobot's robot_link.hpp).
vita_test_needs(ros LIBRARIES vita_qtrobot_srv vita_test_opencv opencv_videoio vita_audio DEFINITIONS ${face_api_dir}
  PLUGINS actuator.qtrobot actuator.tts_flite actuator.speaker sensor.ros_image sensor.console utility.session
          language.template policy.scripted moderation.local detector.face utility.recorder sensor.audio_file
          detector.vad detector.stt_pocketsphinx)
set_source_files_properties(ros/test_qtrobot_srv_md5.cpp PROPERTIES COMPILE_OPTIONS -std=gnu++17)
vita_test_needs(language LIBRARIES vita_exercise
  PLUGINS language.template utility.recorder)
vita_test_needs(audio LIBRARIES vita_audio
  # the audio plugins, and the voice loop's (barge-in, streamed replies) session plugins
  PLUGINS sensor.audio_file sensor.microphone actuator.speaker detector.vad actuator.tts_flite utility.recorder
          sensor.simulated_microphone sensor.text_script utility.speech_stream language.openai
          language.template moderation.local utility.session policy.scripted detector.stt_pocketsphinx)
vita_test_needs(echo LIBRARIES vita_audio
  # the simulated room, and whole spoken sessions in it through configs/robots/speak/voice.toml
  # and configs/robots/listen/parts/
  PLUGINS sensor.audio_file sensor.simulated_microphone sensor.microphone actuator.speaker actuator.tts_flite
          detector.vad detector.stt_pocketsphinx detector.speech_features sensor.text_script utility.recorder utility.session
          policy.scripted policy.dqn language.template moderation.local utility.echo_canceller)
vita_test_needs(openai LIBRARIES vita_openai vita_audio
  # detector.stt_openai behind the VAD on flite speech, actuator.tts_openai into the speaker;
  # the pipeline tests record and fall back to language.template
  PLUGINS language.openai moderation.openai sensor.audio_file detector.vad detector.stt_openai utility.recorder
          actuator.tts_openai actuator.speaker sensor.text_script language.template
          # test_openai_session runs configs/pipelines/vita-llm.toml
          policy.dqn utility.session moderation.local sensor.console actuator.console)
vita_test_needs(speech_features LIBRARIES vita_speech vita_audio
  PLUGINS detector.speech_features sensor.audio_file detector.vad utility.recorder)
vita_test_needs(rupture LIBRARIES vita_rupture vita_seqnn vita_speech vita_face_action
  PLUGINS utility.session detector.rupture)  # the data set, `vita rupture-data`, from-records, the live detector
# The sequence models: gradients, PyTorch (python3-torch, tests only), training, the model file.
vita_test_needs(seqnn LIBRARIES vita_seqnn)
vita_test_needs(policy LIBRARIES vita_dqn vita_atomic_file
  # test_session_transitions trains from records of real `vita run` sessions of
  # configs/pipelines/vita-prescripted.toml
  PLUGINS policy.dqn policy.scripted utility.session language.template moderation.local sensor.console
          actuator.console)
vita_test_needs(face LIBRARIES vita_face_net vita_test_opencv
  DEFINITIONS ${face_api_dir} VITA_FACE_EXPRESSION_DIR="${VITA_FACE_EXPRESSION_SOURCE_DIR}"  # tests/reference.js
  PLUGINS detector.face_expression utility.recorder sensor.image_sequence)
vita_test_needs(vision LIBRARIES vita_face_chain vita_test_opencv opencv_videoio opencv_calib3d
  DEFINITIONS ${face_api_dir}
  PLUGINS sensor.camera sensor.image_sequence detector.face detector.face_landmarks detector.face_expression
          utility.recorder)
# The web face in headless chromium (tests/web_face/driver.mjs), with flite's real visemes, and
# a whole session through configs/robots/speak/webface.toml
vita_test_needs(web_face PLUGINS actuator.web_face actuator.tts_flite actuator.speaker utility.session
                                 language.template moderation.local policy.scripted sensor.console)
# Misty and Furhat against fake robots (tests/support/peers/fake_*.py), and whole sessions
# through their speak files with a typed coachee.
vita_test_needs(http_robots PLUGINS actuator.misty actuator.furhat utility.session language.template
                                   moderation.local policy.scripted sensor.console)
# the swap test runs one session through every speak file, examples/robot_actuator's robot too
vita_test_needs(robots PLUGINS example.line_robot utility.session language.template moderation.local policy.dqn
                               actuator.console sensor.console sensor.simulated_coachee actuator.tts_flite
                               actuator.speaker actuator.qtrobot actuator.web_face actuator.misty
                               actuator.furhat)
vita_test_needs(face_action LIBRARIES vita_face_action vita_face_net dlib::dlib vita_test_opencv
  DEFINITIONS ${face_api_dir} VITA_DLIB_SHAPE_PREDICTOR="${VITA_DLIB_SHAPE_PREDICTOR}"
  # the session test runs the shipped session parts with a camera stand-in
  PLUGINS detector.face_action utility.recorder sensor.image_sequence detector.face_expression utility.session
          language.template moderation.local policy.scripted actuator.console sensor.console)
endif()

# The fixture plugins of tests/plugins that test_plugin and test_config load.
vita_test_needs(plugin PLUGINS test.bad_abi test.leaves test.not_vita test.throws_configure test.throws_ctor
                               test.wrong_name test.other_json
                       TARGETS vita_test_no_entry)
vita_test_needs(runtime PLUGINS test.polling_robot test.counter)
vita_test_needs(config PLUGINS test.typed test.counter test.sink test.echo test.caller test.leaves test.wrong_name
                               test.decided_language test.chooser)

# Dependencies point down: no plugin folder includes another's files or links its libraries,
# and core/ nothing of plugins/ (tests/layout/check_includes.sh). The second test proves the
# check itself on small trees with one violation each.
add_test(NAME layout_dependencies_point_down
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layout/check_includes.sh ${PROJECT_SOURCE_DIR}
          ${CMAKE_CURRENT_SOURCE_DIR}/layout/known_violations.txt)
add_test(NAME layout_check_catches_violations
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layout/check_includes_test.sh ${CMAKE_CURRENT_SOURCE_DIR}/layout/check_includes.sh)

# The echo canceller's whole sessions in the simulated room at -20, 0 and +10 dB ([aec-alone]:
# hidden from the per-case entries) run alone on the machine. They play in real time, twice as
# fast as the wall clock; beside another test on 2 cores the robot's synthesis fell behind its
# line and its voice reached the room up to 1.9 s late, which no room does. Run alone, none did.
if(TARGET test_echo)
  add_test(NAME "echo: the canceller's whole sessions, from a quiet loudspeaker to one 10 dB louder than it played"
    COMMAND test_echo "[aec-alone]" -w NoTests
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties("echo: the canceller's whole sessions, from a quiet loudspeaker to one 10 dB louder than it played"
    PROPERTIES RUN_SERIAL TRUE ENVIRONMENT "VITA_PLUGIN_PATH=")
endif()

if(TARGET vita_tools AND TARGET test_cli)  # vita help lists them
  target_compile_definitions(test_cli PRIVATE VITA_TOOLS_BUILT)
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

# The installed tree with the source and build trees hidden needs root for its mounts (CI
# runs as root); elsewhere ctest lists it as skipped (exit 77), never as passed. It installs
# the whole build, so it needs everything built.
if(TARGET test_install)
  add_test(NAME "install: vita face, run and moderate with the source and build trees out of reach"
    COMMAND sh -c "[ \"$(id -u)\" = 0 ] && command -v unshare >/dev/null || exit 77; exec \"$0\" \"[.installed]\""
            $<TARGET_FILE:test_install>
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties("install: vita face, run and moderate with the source and build trees out of reach" PROPERTIES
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

# Every binary that links face-api's networks runs AVX instructions only inside the AVX
# kernels (plugins/support/face_net/include/vita_face_net/conv_kernels.hpp): no baseline
# function was replaced by an AVX copy at link time.
# Only with the plugins: without a binary that links the networks the check would pass empty.
if(VITA_BUILD_PLUGINS AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND CMAKE_OBJDUMP)
  set(binaries)
  foreach(target vita_plugin_detector_face_expression vita_plugin_detector_face test_face vita_bench)
    if(TARGET ${target})
      list(APPEND binaries $<TARGET_FILE:${target}>)
    endif()
  endforeach()
  add_test(NAME face_kernels_isa_confined
           COMMAND sh ${PROJECT_SOURCE_DIR}/plugins/support/face_net/tests/check_isa_confined.sh ${CMAKE_OBJDUMP} ${binaries})
endif()
