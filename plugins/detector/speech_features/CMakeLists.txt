# The eGeMAPS descriptors and summaries are vita_speech (plugins/support/speech).
vita_add_plugin(NAME detector.speech_features SOURCES speech_features.cpp LIBRARIES vita_speech vita_audio)

# tests/speech_features/*.cpp become test_speech_features, which tests/ defines after plugins/:
# give it the library (unit tests), the sound files and resampler of vita_audio, and make it
# build the plugins its pipeline test runs.
function(vita_speech_features_attach_tests)
  if(TARGET test_speech_features)
    target_link_libraries(test_speech_features PRIVATE vita_speech vita_audio)
    foreach(plugin detector_speech_features sensor_audio_file detector_vad utility_recorder)
      if(TARGET vita_plugin_${plugin})
        add_dependencies(test_speech_features vita_plugin_${plugin})
      endif()
    endforeach()
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL vita_speech_features_attach_tests)
