# vita_core: pipeline files, plugin loading, the ZeroMQ bus, the scheduler and the behaviour
# tree. Linked into the `vita` CLI and the tests.
file(GLOB_RECURSE core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(vita_core STATIC ${core_sources})
target_include_directories(vita_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                     PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(vita_core PUBLIC BOOST_DLL_USE_STD_FS)
target_compile_definitions(vita_core PRIVATE VITA_BIN_TO_PLUGIN_DIR="${VITA_BIN_TO_PLUGIN_DIR}"
  VITA_BIN_TO_DATA_DIR="${VITA_BIN_TO_DATA_DIR}" VITA_PLUGIN_TO_DATA_DIR="${VITA_PLUGIN_TO_DATA_DIR}")
target_compile_options(vita_core PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_core PUBLIC vita::sdk tomlplusplus::tomlplusplus cppzmq Boost::headers
                                       Threads::Threads ${CMAKE_DL_LIBS})
target_link_libraries(vita_core PRIVATE vita_toml_read)

file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(vita ${cli_sources})
target_compile_options(vita PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita PRIVATE vita_core vita_toml_read)
target_link_libraries(vita PRIVATE vita_dqn)  # vita train-policy (plugins/policy/dqn)
install(TARGETS vita RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# vita face (plugins/support/vision): the face chain in process; the expression and SSD
# weights are found in the data folders of detector.face_expression and detector.face.
find_package(OpenCV REQUIRED COMPONENTS imgcodecs videoio)
target_link_libraries(vita PRIVATE vita_face_chain opencv_imgcodecs opencv_videoio)
