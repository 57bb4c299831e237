# vita_speech_features: the eGeMAPS low-level descriptors and their summaries, a static library
# that the plugin, test_speech_features and vita_bench link (Eigen's unsupported FFT and
# polynomial modules do the FFTs and the LPC roots).
add_library(vita_speech_features STATIC src/egemaps.cpp src/summary.cpp)
target_include_directories(vita_speech_features PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vita_speech_features PUBLIC Eigen3::Eigen)
target_compile_options(vita_speech_features PRIVATE ${VITA_WARNINGS})
# Linked into a plugin, whose only exported symbol is the entry point.
set_target_properties(vita_speech_features PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)

vita_add_plugin(NAME detector.speech_features SOURCES speech_features.cpp LIBRARIES vita_speech_features vita_audio)

# tests/speech_features/*.cpp become test_speech_features, which tests/ defines after plugins/:
# give it the library (unit tests), the sound files and resampler of vita_audio, and make it
# build the plugins its pipeline test runs.
function(vita_speech_features_attach_tests)
  if(TARGET test_speech_features)
    target_link_libraries(test_speech_features PRIVATE vita_speech_features vita_audio)
    foreach(plugin detector_speech_features sensor_audio_file detector_vad utility_recorder)
      if(TARGET vita_plugin_${plugin})
        add_dependencies(test_speech_features vita_plugin_${plugin})
      endif()
    endforeach()
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL vita_speech_features_attach_tests)
