# Eight libraries from one source, so the cold-start pipeline loads ten distinct plugin
# files (source, eight relays, sink) as a real pipeline of ten plugins would.
foreach(i RANGE 0 7)
  vita_add_plugin(NAME bench.relay${i} SOURCES relay.cpp OUTPUT_DIRECTORY ${VITA_BENCH_PLUGIN_DIR} NO_INSTALL)
  target_compile_definitions(${VITA_LAST_PLUGIN_TARGET} PRIVATE BENCH_RELAY_NAME="bench.relay${i}")
  list(APPEND VITA_BENCH_PLUGIN_TARGETS ${VITA_LAST_PLUGIN_TARGET})
endforeach()
set(VITA_BENCH_PLUGIN_TARGETS ${VITA_BENCH_PLUGIN_TARGETS} PARENT_SCOPE)
