# Debian's flite1-dev: the library, the US English front end and the four voices.
find_path(FLITE_INCLUDE_DIR flite/flite.h REQUIRED)
set(flite_libs)
foreach(lib flite_cmu_us_slt flite_cmu_us_rms flite_cmu_us_awb flite_cmu_us_kal flite_usenglish flite_cmulex flite)
  find_library(FLITE_${lib} ${lib} REQUIRED)
  list(APPEND flite_libs ${FLITE_${lib}})
endforeach()
vita_add_plugin(NAME actuator.tts_flite SOURCES tts_flite.cpp LIBRARIES vita_audio ${flite_libs} m)
target_include_directories(${VITA_LAST_PLUGIN_TARGET} SYSTEM PRIVATE ${FLITE_INCLUDE_DIR})
