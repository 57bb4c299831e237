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
