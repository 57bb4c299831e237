# vita_add_plugin(NAME <kind.name> SOURCES <files...> [LIBRARIES <targets...>] [NO_INSTALL]
#                 [TARGET <target>])   (TARGET: for a test stand-in that shares a real plugin's NAME)
#
# Builds the shared library vita-<kind.name>.so that `vita` loads for `plugin = "<kind.name>"`.
# In the VITA tree the library goes to <build>/lib/vita/plugins; elsewhere to the caller's
# CMAKE_LIBRARY_OUTPUT_DIRECTORY (or its binary dir). Installs to lib/vita/plugins.
function(vita_add_plugin)
  cmake_parse_arguments(ARG "NO_INSTALL" "NAME;OUTPUT_DIRECTORY;TARGET" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT ARG_NAME OR NOT ARG_SOURCES)
    message(FATAL_ERROR "vita_add_plugin needs NAME and SOURCES")
  endif()
  if(NOT ARG_NAME MATCHES "^[a-z][a-z0-9_]*\\.[a-z0-9_.-]+$")
    message(FATAL_ERROR "vita_add_plugin: NAME '${ARG_NAME}' must look like kind.name")
  endif()
  string(REPLACE "." "_" target "vita_plugin_${ARG_NAME}")
  if(ARG_TARGET)  # a test stand-in for a real plugin of the same NAME
    set(target ${ARG_TARGET})
  endif()
  add_library(${target} MODULE ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE vita::sdk ${ARG_LIBRARIES})
  set_target_properties(${target} PROPERTIES
    PREFIX "" OUTPUT_NAME "vita-${ARG_NAME}"
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  if(ARG_OUTPUT_DIRECTORY)
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${ARG_OUTPUT_DIRECTORY})
  elseif(DEFINED VITA_PLUGIN_OUTPUT_DIR)
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${VITA_PLUGIN_OUTPUT_DIR})
  endif()
  if(DEFINED VITA_WARNINGS)
    target_compile_options(${target} PRIVATE ${VITA_WARNINGS})
  endif()
  if(NOT ARG_NO_INSTALL)
    if(NOT DEFINED VITA_PLUGIN_INSTALL_DIR)
      set(VITA_PLUGIN_INSTALL_DIR lib/vita/plugins)
    endif()
    # Installed plugins sit in <prefix>/lib/vita/plugins, the SDK library in <prefix>/lib.
    set_target_properties(${target} PROPERTIES INSTALL_RPATH "$ORIGIN/../..")
    install(TARGETS ${target} LIBRARY DESTINATION ${VITA_PLUGIN_INSTALL_DIR})
  endif()
  set(VITA_LAST_PLUGIN_TARGET ${target} PARENT_SCOPE)
endfunction()

# vita_add_plugin_data(NAME <kind.name> FILES <files...> [RENAME <file name>] [TARGET <plugin target>])
#
# Installs data files of plugin <kind.name> to <prefix>/share/vita/<kind.name>/, the folder
# the host passes to its nodes as Params::data_dir(). In the VITA tree they are also copied to
# <build>/share/vita/<kind.name>/ when TARGET builds, so the build tree works the same way.
# RENAME names the copy of a single file.
function(vita_add_plugin_data)
  cmake_parse_arguments(ARG "" "NAME;RENAME;TARGET" "FILES" ${ARGN})
  if(NOT ARG_NAME OR NOT ARG_FILES)
    message(FATAL_ERROR "vita_add_plugin_data needs NAME and FILES")
  endif()
  list(LENGTH ARG_FILES file_count)
  if(ARG_RENAME AND NOT file_count EQUAL 1)
    message(FATAL_ERROR "vita_add_plugin_data: RENAME needs exactly one file")
  endif()
  if(NOT DEFINED VITA_DATA_INSTALL_DIR)
    set(VITA_DATA_INSTALL_DIR share/vita)
  endif()
  if(ARG_RENAME)
    install(FILES ${ARG_FILES} DESTINATION ${VITA_DATA_INSTALL_DIR}/${ARG_NAME} RENAME ${ARG_RENAME})
  else()
    install(FILES ${ARG_FILES} DESTINATION ${VITA_DATA_INSTALL_DIR}/${ARG_NAME})
  endif()
  if(NOT DEFINED VITA_DATA_OUTPUT_DIR OR NOT ARG_TARGET)
    return()
  endif()
  set(dir ${VITA_DATA_OUTPUT_DIR}/${ARG_NAME})
  set(outputs)
  foreach(file ${ARG_FILES})
    get_filename_component(file_name ${file} NAME)
    if(ARG_RENAME)
      set(file_name ${ARG_RENAME})
    endif()
    list(APPEND outputs ${dir}/${file_name})
    list(APPEND copies COMMAND ${CMAKE_COMMAND} -E copy_if_different ${file} ${dir}/${file_name})
  endforeach()
  add_custom_command(OUTPUT ${outputs}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${dir} ${copies}
    DEPENDS ${ARG_FILES}
    COMMENT "${ARG_NAME}: data files to ${dir}")
  add_custom_target(${ARG_TARGET}_data ALL DEPENDS ${outputs})
  add_dependencies(${ARG_TARGET} ${ARG_TARGET}_data)
endfunction()
