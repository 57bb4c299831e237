# vita_core: pipeline files, plugin loading, the ZeroMQ bus, the scheduler and the behaviour
# tree. Linked into the `vita` CLI and the tests.
file(GLOB_RECURSE core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(vita_core STATIC ${core_sources})
target_include_directories(vita_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                     PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(vita_core PUBLIC BOOST_DLL_USE_STD_FS)
target_compile_options(vita_core PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_core PUBLIC vita::sdk tomlplusplus::tomlplusplus cppzmq Boost::headers
                                       Threads::Threads ${CMAKE_DL_LIBS})
target_link_libraries(vita_core PRIVATE vita_toml_read)

# vita_cli: what every command shares, vita's own and the vita-<command> tools of tools/
# (registration, running one command, usage errors, checking and running a pipeline file).
add_library(vita_cli STATIC cli/common.cpp)
target_include_directories(vita_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cli)
target_compile_options(vita_cli PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_cli PUBLIC vita_core)

file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
list(REMOVE_ITEM cli_sources ${CMAKE_CURRENT_SOURCE_DIR}/cli/common.cpp)
add_executable(vita ${cli_sources})
target_compile_options(vita PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita PRIVATE vita_cli vita_toml_read)
target_link_libraries(vita PRIVATE vita_dqn)  # vita train-policy (plugins/policy/dqn)
install(TARGETS vita RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# vita face (plugins/support/vision): the face chain in process; the expression and SSD
# weights are found beside the plugins or, in a build tree without that copy, in the npm package.
find_package(OpenCV REQUIRED COMPONENTS imgcodecs videoio)
target_link_libraries(vita PRIVATE vita_face_chain opencv_imgcodecs opencv_videoio)
target_compile_definitions(vita PRIVATE
  VITA_FACE_EXPRESSION_MODEL_FALLBACK="${PROJECT_SOURCE_DIR}/plugins/detector/face_expression/node_modules/@vladmandic/face-api/model"
  VITA_FACE_SSD_MODEL_FALLBACK="${PROJECT_SOURCE_DIR}/plugins/detector/face_expression/node_modules/@vladmandic/face-api/model")
