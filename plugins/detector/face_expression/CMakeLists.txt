# vita_face_expression_net: face-api's expression network in C++ (Eigen), a static library
# that the plugin, the tests and vita_bench link.
add_library(vita_face_expression_net STATIC expression_net.cpp conv_ops.cpp ssd_mobilenet.cpp
            tiny_face_detector.cpp circumplex.cpp)
target_include_directories(vita_face_expression_net PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vita_face_expression_net PUBLIC Eigen3::Eigen PRIVATE nlohmann_json::nlohmann_json)
target_compile_options(vita_face_expression_net PRIVATE ${VITA_WARNINGS})
# Linked into a plugin, whose only exported symbol is the entry point.
set_target_properties(vita_face_expression_net PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
# The AVX2+FMA and AVX-512 convolution kernels, chosen at run time on CPUs that have them. No
# ISA flag on any file: the kernels carry __attribute__((target(...))) on each function and
# use no Eigen, so no weak symbol compiled for AVX can replace a baseline one (conv_kernels.hpp).
# conv_kernels.cpp (baseline) picks them.
target_sources(vita_face_expression_net PRIVATE conv_kernels.cpp)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(vita_face_expression_net PRIVATE conv_kernels_avx2.cpp conv_kernels_avx512.cpp)
  target_compile_definitions(vita_face_expression_net PRIVATE VITA_FACE_AVX2_KERNELS)
endif()

vita_add_plugin(NAME detector.face_expression SOURCES face_expression.cpp
                LIBRARIES vita_face_chain ${CMAKE_DL_LIBS})

# The weights come from npm (package.json here; .ci/dev.sh runs `npm ci`). Each plugin that
# runs one of face-api's networks reads its files from its data folder, share/vita/<plugin
# name>/, in the build tree and after `cmake --install` alike (Params::data_dir()).
# This plugin's expression model, and the SSD MobileNet v1 and the tiny face detector of
# detector.face's ssd_mobilenet and tiny_face backends (that plugin's folder comes before this
# one, so its target exists here).
# Cached: the deferred function below runs in the top directory's scope.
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
  # Every binary that links the network runs AVX instructions only inside the AVX kernels
  # (conv_kernels.hpp): no baseline function was replaced by an AVX copy at link time.
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND CMAKE_OBJDUMP)
    set(binaries)
    foreach(target vita_plugin_detector_face_expression vita_plugin_detector_face test_face vita_bench)
      if(TARGET ${target})
        list(APPEND binaries $<TARGET_FILE:${target}>)
      endif()
    endforeach()
    add_test(NAME face_kernels_isa_confined
             COMMAND sh ${VITA_FACE_EXPRESSION_SOURCE_DIR}/tests/check_isa_confined.sh ${CMAKE_OBJDUMP} ${binaries})
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL vita_face_expression_attach_tests)
