# vita_openai: what the plugins of OpenAI-compatible APIs (language.openai, moderation.openai,
# detector.stt_openai, actuator.tts_openai) share: the server-sent-events parser, request
# building, reply parsing and error texts, sentence splitting; their HTTP client is vita_http.
# (Exercise files are read with vita_exercise, plugins/support/exercise.) A static library,
# linked into each plugin, so the plugins stay single self-contained .so files.
add_library(vita_openai STATIC
  src/sse.cpp
  src/sentences.cpp
  src/api.cpp)
target_include_directories(vita_openai PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(vita_openai PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_openai
  PUBLIC vita_http nlohmann_json::nlohmann_json)
# Each plugin carries a copy; hidden symbols keep the copies from interposing on each other
# when the host loads several of them into one process.
set_target_properties(vita_openai PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
