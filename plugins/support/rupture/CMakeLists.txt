# vita_rupture: the interaction-rupture data set (the per-recording CSV files, resampling,
# windows, z-normalisation, NearMiss, cross-validation folds, the synthetic set), a static
# library that `vita rupture-data` and test_rupture link. It takes the feature names from
# vita_speech and vita_face_action, so the project has one list of them.
add_library(vita_rupture STATIC src/data.cpp src/windows.cpp src/normalise.cpp src/near_miss.cpp src/folds.cpp
                                src/synth.cpp src/records.cpp src/live.cpp)
target_include_directories(vita_rupture PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vita_rupture PUBLIC Eigen3::Eigen PRIVATE vita_speech vita_face_action vita_atomic_file)
target_compile_options(vita_rupture PRIVATE ${VITA_WARNINGS})
# Linked into a plugin (the live detector, next), whose only exported symbol is the entry point.
set_target_properties(vita_rupture PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
