# vita_exercise: the exercise-file loader and the scripted lines every language back-end says
# the same way. A static library, linked into each language plugin (LIBRARIES vita_exercise),
# so the plugins stay single self-contained .so files.
add_library(vita_exercise STATIC src/exercise.cpp src/answer.cpp)
target_include_directories(vita_exercise PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vita_exercise PRIVATE vita_toml_read)
target_compile_options(vita_exercise PRIVATE ${VITA_WARNINGS})
# Linked into plugins, whose only exported symbol is the entry point; hidden symbols keep the
# copies in two plugins loaded into one host from interposing on each other.
set_target_properties(vita_exercise PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
