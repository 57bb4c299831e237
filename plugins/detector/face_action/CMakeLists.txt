# The estimator and the OpenFace CSV reader are vita_face_action (plugins/support/face_action).
vita_add_plugin(NAME detector.face_action SOURCES face_action.cpp LIBRARIES vita_face_action)

# tests/face_action/*.cpp become test_face_action, which tests/ defines after plugins/: once
# the whole tree is read, give it the estimator, dlib (68 landmarks of real faces, from
# libdlib-data's shape predictor) and OpenCV (to read face-api's demo photos).
set(VITA_DLIB_SHAPE_PREDICTOR /usr/share/dlib/shape_predictor_68_face_landmarks.dat CACHE FILEPATH
    "dlib's 68-point shape predictor (Debian: libdlib-data), for the face_action tests and vita_bench")
function(vita_face_action_attach_tests)
  if(TARGET test_face_action)
    find_package(dlib REQUIRED)
    find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
    # The session test cuts face crops as tests/face does (its support header needs the network's).
    target_link_libraries(test_face_action PRIVATE vita_face_action vita_face_net dlib::dlib ${OpenCV_LIBS})
    target_include_directories(test_face_action SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
    target_compile_definitions(test_face_action PRIVATE
      VITA_FACE_API_DIR="${VITA_FACE_API_DIR}"
      VITA_DLIB_SHAPE_PREDICTOR="${VITA_DLIB_SHAPE_PREDICTOR}")
    add_dependencies(test_face_action vita_plugin_detector_face_action)
    # The session test runs the shipped session parts with a camera stand-in.
    foreach(plugin vita_plugin_utility_recorder vita_plugin_sensor_image_sequence vita_plugin_detector_face_expression
                   vita_plugin_utility_session vita_plugin_language_template vita_plugin_moderation_local
                   vita_plugin_policy_scripted vita_plugin_actuator_console vita_plugin_sensor_console)
      if(TARGET ${plugin})
        add_dependencies(test_face_action ${plugin})
      endif()
    endforeach()
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL vita_face_action_attach_tests)
