vita_add_plugin(NAME actuator.web_face SOURCES web_face.cpp face_server.cpp LIBRARIES Boost::headers Threads::Threads)

# The page (HTML, script, style) is the plugin's data: the node reads it from its data folder,
# share/vita/actuator.web_face/, in the build tree and after `cmake --install` alike
# (Params::data_dir()), or from `page_dir`.
vita_add_plugin_data(NAME actuator.web_face TARGET ${VITA_LAST_PLUGIN_TARGET}
                     FILES ${CMAKE_CURRENT_SOURCE_DIR}/page/index.html ${CMAKE_CURRENT_SOURCE_DIR}/page/face.js
                           ${CMAKE_CURRENT_SOURCE_DIR}/page/face.css)
