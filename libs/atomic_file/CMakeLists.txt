# vita_atomic_file: a file replaced whole or not at all (the policy models, the rupture models
# and data files). The policy's support library, the sequence models' and the rupture data's
# all write such files and none may depend on another, so it lives here. Static, hidden
# symbols: a plugin stays one self-contained .so.
add_library(vita_atomic_file STATIC src/write.cpp)
target_include_directories(vita_atomic_file PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(vita_atomic_file PUBLIC cxx_std_20)
target_compile_options(vita_atomic_file PRIVATE ${VITA_WARNINGS})
set_target_properties(vita_atomic_file PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
