# vita_seqnn: recurrent sequence classifiers (LSTM, GRU, bidirectional, stacked, a sigmoid head)
# with their training and model file, for the interaction-rupture detector and its training
# tool. Model files are replaced whole (libs/atomic_file).
file(GLOB vita_seqnn_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(vita_seqnn STATIC ${vita_seqnn_sources})
target_include_directories(vita_seqnn PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(vita_seqnn PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_seqnn PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE vita_atomic_file)
# Linked into a plugin (detector.rupture), whose only exported symbol is the entry point.
set_target_properties(vita_seqnn PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
