# vita_speech: the eGeMAPS low-level descriptors and their summaries, a static library that
# detector.speech_features, test_speech_features and vita_bench link (Eigen's unsupported FFT
# and polynomial modules do the FFTs and the LPC roots).
add_library(vita_speech STATIC src/egemaps.cpp src/summary.cpp)
target_include_directories(vita_speech PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vita_speech PUBLIC Eigen3::Eigen)
target_compile_options(vita_speech PRIVATE ${VITA_WARNINGS})
# Linked into a plugin, whose only exported symbol is the entry point.
set_target_properties(vita_speech PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
