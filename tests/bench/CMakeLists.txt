# vita_bench and its plugins. The bench.* plugins go to their own folder so that they never
# mix with the real plugins or the test fixtures.
set(VITA_BENCH_PLUGIN_DIR ${PROJECT_BINARY_DIR}/bench-plugins)
set(VITA_BENCH_PLUGIN_TARGETS)
foreach(name source sink relay)
  add_subdirectory(plugins/${name})
endforeach()

add_executable(vita_bench main.cpp common.cpp bus_latency.cpp tree_lateness.cpp cold_start.cpp audio_dsp.cpp audio_tts.cpp)
target_compile_options(vita_bench PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_bench PRIVATE vita_core vita_audio)
target_compile_definitions(vita_bench PRIVATE VITA_BENCH_PLUGIN_DIR="${VITA_BENCH_PLUGIN_DIR}"
                                              VITA_PLUGIN_DIR="${VITA_PLUGIN_OUTPUT_DIR}")
add_dependencies(vita_bench ${VITA_BENCH_PLUGIN_TARGETS})
# The tts section runs the real actuator.tts_flite, actuator.speaker and utility.recorder.
foreach(plugin vita_plugin_actuator_tts_flite vita_plugin_actuator_speaker vita_plugin_utility_recorder)
  if(TARGET ${plugin})
    add_dependencies(vita_bench ${plugin})
  endif()
endforeach()

# Only that it runs and writes valid JSON: timings on a shared CI machine prove nothing.
add_test(NAME bench_smoke
         COMMAND ${CMAKE_COMMAND} -DBENCH=$<TARGET_FILE:vita_bench> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/bench_smoke.json
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/smoke.cmake)
set_tests_properties(bench_smoke PROPERTIES TIMEOUT 120 ENVIRONMENT "VITA_PLUGIN_PATH=" RUN_SERIAL TRUE)
