# vita_face_action: the geometric action-unit estimator and the OpenFace CSV reader, a static
# library that detector.face_action, test_face_action and vita_bench link.
add_library(vita_face_action STATIC src/action_units.cpp src/openface_csv.cpp)
target_include_directories(vita_face_action PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(vita_face_action PRIVATE ${VITA_WARNINGS})
# Linked into a plugin, whose only exported symbol is the entry point.
set_target_properties(vita_face_action PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
