# The rule data lives in rules.toml beside this file and is compiled into the library, so an
# installed plugin needs no data directory; editing rules.toml re-runs CMake and rebuilds.
set(rules_file ${CMAKE_CURRENT_SOURCE_DIR}/rules.toml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${rules_file})
file(READ ${rules_file} VITA_MODERATION_RULES)
configure_file(builtin_rules.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/builtin_rules.cpp @ONLY)

vita_add_plugin(NAME moderation.local
  SOURCES moderation_local.cpp screen.cpp ${CMAKE_CURRENT_BINARY_DIR}/builtin_rules.cpp
  LIBRARIES vita_toml_read)
target_include_directories(${VITA_LAST_PLUGIN_TARGET} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
