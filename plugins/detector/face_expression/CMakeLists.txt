# vita_face_expression_net: face-api's expression network in C++ (Eigen), a static library
# that the plugin, the tests and vita_bench link.
add_library(vita_face_expression_net STATIC expression_net.cpp conv_ops.cpp ssd_mobilenet.cpp circumplex.cpp)
target_include_directories(vita_face_expression_net PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vita_face_expression_net PUBLIC Eigen3::Eigen PRIVATE nlohmann_json::nlohmann_json)
target_compile_options(vita_face_expression_net PRIVATE ${VITA_WARNINGS})
# Linked into a plugin, whose only exported symbol is the entry point.
set_target_properties(vita_face_expression_net PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)

vita_add_plugin(NAME detector.face_expression SOURCES face_expression.cpp
                LIBRARIES vita_face_chain ${CMAKE_DL_LIBS})

# The weights come from npm (package.json here; .ci/dev.sh runs `npm ci`). The plugin reads
# them from detector.face_expression/ beside its own library, the same relative place in the
# build tree and after `cmake --install`; the package's model folder in node_modules is the
# fallback compiled in for a build tree whose copy is missing.
# Cached: the deferred function below runs in the top directory's scope.
set(VITA_FACE_API_DIR ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/@vladmandic/face-api CACHE INTERNAL "")
set(VITA_FACE_EXPRESSION_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "")
set(face_api_dir ${VITA_FACE_API_DIR})
set(face_model_source ${face_api_dir}/model)
set(face_model_files face_expression_model-weights_manifest.json face_expression_model.bin)
target_compile_definitions(${VITA_LAST_PLUGIN_TARGET} PRIVATE
  VITA_FACE_EXPRESSION_MODEL_FALLBACK="${face_model_source}")
set(face_model_outputs)
foreach(file ${face_model_files})
  list(APPEND face_model_outputs ${VITA_PLUGIN_OUTPUT_DIR}/detector.face_expression/${file})
endforeach()
if(EXISTS ${face_model_source}/face_expression_model.bin)
  set(face_model_inputs)
  foreach(file ${face_model_files})
    list(APPEND face_model_inputs ${face_model_source}/${file})
  endforeach()
  add_custom_command(OUTPUT ${face_model_outputs}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${VITA_PLUGIN_OUTPUT_DIR}/detector.face_expression
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${face_model_inputs} ${VITA_PLUGIN_OUTPUT_DIR}/detector.face_expression/
    DEPENDS ${face_model_inputs}
    COMMENT "detector.face_expression: face-api expression weights beside the plugin")
  add_custom_target(vita_face_expression_model ALL DEPENDS ${face_model_outputs})
  add_dependencies(${VITA_LAST_PLUGIN_TARGET} vita_face_expression_model)
  install(FILES ${face_model_inputs} DESTINATION ${VITA_PLUGIN_INSTALL_DIR}/detector.face_expression)
else()
  message(WARNING "detector.face_expression: ${face_model_source} is missing; run `npm ci` in "
                  "${CMAKE_CURRENT_SOURCE_DIR} (or bash .ci/dev.sh build) and re-run cmake, "
                  "or give the plugin a `model_dir`")
endif()

# tests/face/*.cpp become test_face, which tests/ defines after plugins/: once the whole tree
# is read, give it the network, OpenCV (to cut crops from the package's demo photos) and the
# places of the reference script and the package.
function(vita_face_expression_attach_tests)
  if(TARGET test_face)
    find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
    target_link_libraries(test_face PRIVATE vita_face_expression_net ${OpenCV_LIBS})
    target_include_directories(test_face SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
    target_compile_definitions(test_face PRIVATE
      VITA_FACE_API_DIR="${VITA_FACE_API_DIR}"
      VITA_FACE_EXPRESSION_DIR="${VITA_FACE_EXPRESSION_SOURCE_DIR}")
    add_dependencies(test_face vita_plugin_detector_face_expression)
    foreach(plugin vita_plugin_utility_recorder vita_plugin_sensor_image_sequence)
      if(TARGET ${plugin})
        add_dependencies(test_face ${plugin})
      endif()
    endforeach()
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL vita_face_expression_attach_tests)
