# vita_bench and its plugins. The bench.* plugins go to their own folder so that they never
# mix with the real plugins or the test fixtures.
set(VITA_BENCH_PLUGIN_DIR ${PROJECT_BINARY_DIR}/bench-plugins)
set(VITA_BENCH_PLUGIN_TARGETS)
foreach(name source sink relay)
  add_subdirectory(plugins/${name})
endforeach()

add_executable(vita_bench main.cpp common.cpp bus_latency.cpp tree_lateness.cpp cold_start.cpp face_expression.cpp face_chain.cpp
                          conv_kernels.cpp face_action.cpp
                          audio_dsp.cpp audio_tts.cpp audio_stt.cpp)
target_compile_options(vita_bench PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_bench PRIVATE vita_core vita::testing vita_audio vita_speech)
# The face expression section runs detector.face_expression's network on crops of face-api's
# demo photos (OpenCV decodes them).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
# Section `vision`: the whole face chain (vita_vision: dlib detection and landmarks, the net).
target_link_libraries(vita_bench PRIVATE vita_face_net vita_face_chain ${OpenCV_LIBS})
target_include_directories(vita_bench SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(vita_bench PRIVATE VITA_FACE_API_DIR="${VITA_FACE_API_DIR}")
# The action section: dlib's landmarks of those photos into detector.face_action's estimator
# and the real plugin.
find_package(dlib REQUIRED)
target_link_libraries(vita_bench PRIVATE vita_face_action dlib::dlib)
target_compile_definitions(vita_bench PRIVATE VITA_DLIB_SHAPE_PREDICTOR="${VITA_DLIB_SHAPE_PREDICTOR}")
add_dependencies(vita_bench vita_plugin_detector_face_action)
target_compile_definitions(vita_bench PRIVATE VITA_BENCH_PLUGIN_DIR="${VITA_BENCH_PLUGIN_DIR}"
                                              VITA_PLUGIN_DIR="${VITA_PLUGIN_OUTPUT_DIR}")
add_dependencies(vita_bench ${VITA_BENCH_PLUGIN_TARGETS})
# The tts section runs the real actuator.tts_flite, actuator.speaker and utility.recorder; the
# stt section sensor.audio_file, detector.vad and detector.stt_pocketsphinx.
foreach(plugin vita_plugin_actuator_tts_flite vita_plugin_actuator_speaker vita_plugin_utility_recorder
               vita_plugin_sensor_audio_file vita_plugin_detector_vad vita_plugin_detector_stt_pocketsphinx)
  if(TARGET ${plugin})
    add_dependencies(vita_bench ${plugin})
  endif()
endforeach()

# Sections `policy` and `language`: the real policy.dqn and language.template plugins called
# directly (node_bench.hpp); vita_dqn makes the generic model and times the adaptive turn's
# parts; the host-side fake context comes from the plugin tests' helpers.
target_sources(vita_bench PRIVATE node_bench.cpp policy_decide.cpp template_generate.cpp moderation_check.cpp)
target_link_libraries(vita_bench PRIVATE vita_dqn vita_atomic_file)
target_include_directories(vita_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(vita_bench PRIVATE VITA_BENCH_REAL_PLUGIN_DIR="${VITA_PLUGIN_OUTPUT_DIR}"
                                              VITA_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(vita_bench vita_plugin_policy_dqn vita_plugin_language_template vita_plugin_moderation_local)

# Section `turn`: the spoken session, a streamed reply from a local server speaking the OpenAI
# protocol (the tests' fake server), and barge-in, all with the real plugins.
target_sources(vita_bench PRIVATE turn_latency.cpp)
target_link_libraries(vita_bench PRIVATE vita_test_fake_openai)
foreach(plugin sensor_simulated_microphone sensor_text_script detector_vad utility_speech_stream language_openai
               moderation_local utility_session policy_scripted)
  add_dependencies(vita_bench vita_plugin_${plugin})
endforeach()

# Section `ros`: actuator.qtrobot and sensor.ros_image into detector.face, against roscore and
# the rospy fake QTrobot.
target_sources(vita_bench PRIVATE ros_qtrobot.cpp)
add_dependencies(vita_bench vita_plugin_actuator_qtrobot vita_plugin_sensor_ros_image vita_plugin_detector_face)

# The web face: a line to the mouth moving in headless chromium (a program of its own: it needs
# the browser driver of tests/web_face). Built when the plugin is.
if(TARGET vita_plugin_actuator_web_face)
  add_executable(vita_bench_web_face web_face.cpp common.cpp)
  target_compile_options(vita_bench_web_face PRIVATE ${VITA_WARNINGS})
  target_link_libraries(vita_bench_web_face PRIVATE vita_core vita::testing)
  target_include_directories(vita_bench_web_face PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  target_compile_definitions(vita_bench_web_face PRIVATE VITA_BENCH_REAL_PLUGIN_DIR="${VITA_PLUGIN_OUTPUT_DIR}"
                                                         VITA_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(vita_bench_web_face vita_plugin_actuator_web_face vita_plugin_actuator_tts_flite)
  # That it runs, in chromium, and writes its JSON; the figures come from runs by hand.
  add_test(NAME bench_web_face_smoke
           COMMAND vita_bench_web_face --quick --out ${CMAKE_CURRENT_BINARY_DIR}/bench_web_face_smoke.json)
  set_tests_properties(bench_web_face_smoke PROPERTIES TIMEOUT 120 ENVIRONMENT "VITA_PLUGIN_PATH=" RUN_SERIAL TRUE)
endif()

# Section `robots`: actuator.misty and actuator.furhat against the tests' fake robots.
target_sources(vita_bench PRIVATE robot_http.cpp)
add_dependencies(vita_bench vita_plugin_actuator_misty vita_plugin_actuator_furhat)

# Section `seqnn`: the rupture models' inference per 10 s window (vita_seqnn).
target_sources(vita_bench PRIVATE seqnn_inference.cpp)
target_link_libraries(vita_bench PRIVATE vita_seqnn)

# Only that it runs and writes valid JSON: timings on a shared CI machine prove nothing.
add_test(NAME bench_smoke
         COMMAND ${CMAKE_COMMAND} -DBENCH=$<TARGET_FILE:vita_bench> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/bench_smoke.json
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/smoke.cmake)
set_tests_properties(bench_smoke PROPERTIES TIMEOUT 120 ENVIRONMENT "VITA_PLUGIN_PATH=" RUN_SERIAL TRUE)

# The send timeline the bus section's senders share (plugins/source/send_schedule.hpp).
add_executable(test_bench_schedule send_schedule_test.cpp)
target_compile_options(test_bench_schedule PRIVATE ${VITA_WARNINGS})
target_link_libraries(test_bench_schedule PRIVATE vita_test_main)
catch_discover_tests(test_bench_schedule)
