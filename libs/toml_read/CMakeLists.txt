# vita_toml_read: every TOML file VITA reads, read within the same limits and with errors as
# "file:line:column: message" (read.hpp), and the one form in which its readers refuse a
# value, "file:line:column: key: expected X, got Y" (value.hpp). Core (pipelines, vita moderate, vita simulate) and plugins
# (exercises, moderation rules, personas, studies) both read TOML, and neither may depend on
# the other, so it lives here. A static library: a plugin stays one self-contained .so.
add_library(vita_toml_read STATIC src/read.cpp src/value.cpp)
add_library(vita::toml_read ALIAS vita_toml_read)
target_include_directories(vita_toml_read PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(vita_toml_read PUBLIC cxx_std_20)
target_compile_options(vita_toml_read PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_toml_read PUBLIC tomlplusplus::tomlplusplus)
# Linked into plugins, whose only exported symbol is the entry point; hidden symbols keep the
# copies in two plugins loaded into one host from interposing on each other.
set_target_properties(vita_toml_read PROPERTIES EXPORT_NAME toml_read
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)

# Installed with the SDK, for third-party plugins that read TOML files of their own:
# find_package(vita COMPONENTS toml_read) gives vita::toml_read (it needs TOML++).
install(TARGETS vita_toml_read EXPORT vitaTomlReadTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/vita_toml_read DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT vitaTomlReadTargets NAMESPACE vita:: DESTINATION ${VITA_CMAKE_INSTALL_DIR})
