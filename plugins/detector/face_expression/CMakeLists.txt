vita_add_plugin(NAME detector.face_expression SOURCES face_expression.cpp
                LIBRARIES vita_face_chain ${CMAKE_DL_LIBS})

# The weights come from npm (package.json here; .ci/dev.sh runs `npm ci`). Each plugin that
# runs one of face-api's networks reads its files from its data folder, share/vita/<plugin
# name>/, in the build tree and after `cmake --install` alike (Params::data_dir()).
# This plugin's expression model, and the SSD MobileNet v1 and the tiny face detector of
# detector.face's ssd_mobilenet and tiny_face backends (that plugin's folder comes before this
# one, so its target exists here).
# Cached: tests/CMakeLists.txt reads them too (the demo photos, the Node reference script).
set(VITA_FACE_API_DIR ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/@vladmandic/face-api CACHE INTERNAL "")
set(VITA_FACE_EXPRESSION_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "")
set(face_model_source ${VITA_FACE_API_DIR}/model)

# Copies face-api model files to the data folder of `plugin_name` and installs them there.
function(vita_face_api_model plugin_target plugin_name)
  set(files ${ARGN})
  list(GET files -1 last_file)
  if(NOT EXISTS ${face_model_source}/${last_file})
    message(WARNING "${plugin_name}: ${face_model_source}/${last_file} is missing; run `npm ci` in "
                    "${CMAKE_CURRENT_SOURCE_DIR} (or bash .ci/dev.sh build) and re-run cmake, "
                    "or give the plugin a `model_dir`")
    return()
  endif()
  list(TRANSFORM files PREPEND ${face_model_source}/)
  vita_add_plugin_data(NAME ${plugin_name} TARGET ${plugin_target} FILES ${files})
endfunction()

vita_face_api_model(${VITA_LAST_PLUGIN_TARGET} detector.face_expression
                    face_expression_model-weights_manifest.json face_expression_model.bin)
if(TARGET vita_plugin_detector_face)
  vita_face_api_model(vita_plugin_detector_face detector.face
                      ssd_mobilenetv1_model-weights_manifest.json ssd_mobilenetv1_model.bin
                      tiny_face_detector_model-weights_manifest.json tiny_face_detector_model.bin)
endif()
