# vita_audio: the audio pieces the audio plugins share (sound files via libsndfile, ALSA
# streams, the resampler, the voice activity detector and the end-of-turn tracker). A static
# library linked into each plugin, so that every plugin stays one self-contained .so, and into
# test_audio for the unit tests of the DSP.
find_package(PkgConfig REQUIRED)
find_package(ALSA REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)

file(GLOB vita_audio_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(vita_audio STATIC ${vita_audio_sources})
target_include_directories(vita_audio PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(vita_audio PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_audio PUBLIC vita::sdk PRIVATE PkgConfig::SNDFILE ALSA::ALSA)
# Hidden symbols keep the copies inside several plugins from interposing on each other.
set_target_properties(vita_audio PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)

# tests/audio/*.cpp become test_audio, which tests/ defines after plugins/: give it the
# library (unit tests) and make it build the audio plugins its pipeline tests run.
function(vita_audio_attach_tests)
  if(TARGET test_audio)
    target_link_libraries(test_audio PRIVATE vita_audio)
    # The voice-loop tests (barge-in, streamed replies) also run the session's plugins.
    foreach(plugin sensor_audio_file sensor_microphone actuator_speaker detector_vad actuator_tts_flite utility_recorder
                   sensor_simulated_microphone sensor_text_script utility_speech_stream language_openai
                   language_template moderation_local utility_session policy_scripted detector_stt_pocketsphinx)
      if(TARGET vita_plugin_${plugin})
        add_dependencies(test_audio vita_plugin_${plugin})
      endif()
    endforeach()
  endif()
  # test_openai runs detector.stt_openai behind the VAD on flite speech, and actuator.tts_openai
  # into the speaker (tests/openai).
  if(TARGET test_openai)
    target_link_libraries(test_openai PRIVATE vita_audio)
    foreach(plugin sensor_audio_file detector_vad detector_stt_openai utility_recorder actuator_tts_openai actuator_speaker
                   sensor_text_script)
      if(TARGET vita_plugin_${plugin})
        add_dependencies(test_openai vita_plugin_${plugin})
      endif()
    endforeach()
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL vita_audio_attach_tests)
