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
target_link_libraries(vita_core PUBLIC vita_toml_read)  # vita/core/toml_util.hpp includes it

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
install(TARGETS vita RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
