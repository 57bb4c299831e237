# plugins/support/<lib>/: the static libraries that several plugins (and the tests, the bench
# and the tools) share. They come first, one by one, each after the libraries it links, so
# that every plugin below finds its libraries already defined. None of them is a plugin.
add_subdirectory(support/audio)
add_subdirectory(support/exercise)
add_subdirectory(support/http)
add_subdirectory(support/openai)     # links vita_http
add_subdirectory(support/face_net)
add_subdirectory(support/vision)     # links vita_face_net
add_subdirectory(support/dqn)
add_subdirectory(support/seqnn)     # links vita_dqn (its atomic file write)
add_subdirectory(support/face_action)
add_subdirectory(support/speech)
add_subdirectory(support/rupture)  # links vita_speech and vita_face_action
add_subdirectory(support/ros)
add_subdirectory(support/robot_http) # links vita_http

# A support folder left out of the list above would be silently missing.
get_property(support_added DIRECTORY PROPERTY SUBDIRECTORIES)
file(GLOB support_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/support/*)
foreach(dir ${support_dirs})
  if(EXISTS ${dir}/CMakeLists.txt AND NOT dir IN_LIST support_added)
    message(FATAL_ERROR "${dir} is not added in ${CMAKE_CURRENT_LIST_FILE}: add it among the support libraries")
  endif()
endforeach()

# Every other plugins/<kind>/<name>/ with a CMakeLists.txt is one plugin. A plugin links only
# the SDK and libraries of support/, never another plugin's folder (tests/layout checks it).
file(GLOB plugin_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*/*)
foreach(dir ${plugin_dirs})
  if(EXISTS ${dir}/CMakeLists.txt AND NOT dir MATCHES "/support/[^/]+$")
    add_subdirectory(${dir})
  endif()
endforeach()
