vita_add_plugin(NAME detector.face_expression SOURCES face_expression.cpp
                LIBRARIES vita_face_chain ${CMAKE_DL_LIBS})

# The weights come from npm (package.json here; .ci/dev.sh runs `npm ci`). Each plugin that
# runs one of face-api's networks reads its files from <plugin name>/ beside its own library,
# the same relative place in the build tree and after `cmake --install`; the package's model
# folder in node_modules is the fallback compiled in for a build tree whose copy is missing.
# This plugin's expression model, and the SSD MobileNet v1 and the tiny face detector of
# detector.face's ssd_mobilenet and tiny_face backends (that plugin's folder comes before this
# one, so its target exists here).
# Cached: tests/CMakeLists.txt reads them too (the demo photos, the Node reference script).
set(VITA_FACE_API_DIR ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/@vladmandic/face-api CACHE INTERNAL "")
set(VITA_FACE_EXPRESSION_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "")
set(face_model_source ${VITA_FACE_API_DIR}/model)

# Copies face-api model files beside the plugins as <plugin>/FILE for `plugin_target`, installs
# them there, and compiles the package's model folder into the plugin as `fallback_macro`.
function(vita_face_api_model plugin_target plugin_name fallback_macro)
  set(files ${ARGN})
  target_compile_definitions(${plugin_target} PRIVATE ${fallback_macro}="${face_model_source}")
  list(GET files -1 last_file)
  if(NOT EXISTS ${face_model_source}/${last_file})
    message(WARNING "${plugin_name}: ${face_model_source}/${last_file} is missing; run `npm ci` in "
                    "${CMAKE_CURRENT_SOURCE_DIR} (or bash .ci/dev.sh build) and re-run cmake, "
                    "or give the plugin a `model_dir`")
    return()
  endif()
  set(inputs)
  set(outputs)
  foreach(file ${files})
    list(APPEND inputs ${face_model_source}/${file})
    list(APPEND outputs ${VITA_PLUGIN_OUTPUT_DIR}/${plugin_name}/${file})
  endforeach()
  add_custom_command(OUTPUT ${outputs}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${VITA_PLUGIN_OUTPUT_DIR}/${plugin_name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${inputs} ${VITA_PLUGIN_OUTPUT_DIR}/${plugin_name}/
    DEPENDS ${inputs}
    COMMENT "${plugin_name}: face-api weights beside the plugin")
  add_custom_target(${plugin_target}_face_api_model ALL DEPENDS ${outputs})
  add_dependencies(${plugin_target} ${plugin_target}_face_api_model)
  install(FILES ${inputs} DESTINATION ${VITA_PLUGIN_INSTALL_DIR}/${plugin_name})
endfunction()

vita_face_api_model(${VITA_LAST_PLUGIN_TARGET} detector.face_expression VITA_FACE_EXPRESSION_MODEL_FALLBACK
                    face_expression_model-weights_manifest.json face_expression_model.bin)
if(TARGET vita_plugin_detector_face)
  vita_face_api_model(vita_plugin_detector_face detector.face VITA_FACE_SSD_MODEL_FALLBACK
                      ssd_mobilenetv1_model-weights_manifest.json ssd_mobilenetv1_model.bin
                      tiny_face_detector_model-weights_manifest.json tiny_face_detector_model.bin)
endif()
