# vita_http: the one libcurl client of VITA's plugins, used through vita_openai (language,
# moderation, speech-to-text and text-to-speech against OpenAI-compatible APIs) and through
# vita_robot_http (actuator.misty, actuator.furhat). A static library, linked into each
# plugin, so the plugins stay single self-contained .so files.
find_package(CURL REQUIRED)

add_library(vita_http STATIC src/client.cpp)
target_include_directories(vita_http PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(vita_http PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_http PRIVATE CURL::libcurl)
# Several plugins carry a copy; hidden symbols keep the copies from interposing on each other
# when the host loads them into one process.
set_target_properties(vita_http PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
