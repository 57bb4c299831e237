# vita_openai: what language.openai and moderation.openai share — the libcurl client, the
# server-sent-events parser, request building, reply parsing and error texts, sentence
# splitting. (Exercise files are read with vita_exercise, plugins/support/exercise.) A static
# library, linked into each plugin, so the plugins stay single self-contained .so files.
find_package(CURL REQUIRED)

add_library(vita_openai STATIC
  src/http.cpp
  src/sse.cpp
  src/sentences.cpp
  src/api.cpp)
target_include_directories(vita_openai PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(vita_openai PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_openai
  PUBLIC nlohmann_json::nlohmann_json
  PRIVATE CURL::libcurl)
# Both plugins carry a copy; hidden symbols keep the copies from interposing on each other
# when the host loads both libraries into one process.
set_target_properties(vita_openai PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
