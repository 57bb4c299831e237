# tools/: the coaching commands above the plugins, one executable each, vita-<command>, which
# `vita <command>` finds beside itself (or on PATH) and runs (docs/architecture.md: Commands).
# They share vita_cli with `vita` and link vita_core; a plugin's own library only where the
# command must (train-policy's dqn); the rest load plugins at run time in a small pipeline.
add_library(vita_tool_main OBJECT src/tool_main.cpp)
target_compile_options(vita_tool_main PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_tool_main PUBLIC vita_cli)

# Every tool, for the test programs that run them (tests/CMakeLists.txt).
add_custom_target(vita_tools)

# vita_tool(COMMAND [LIBRARY...]): vita-COMMAND from src/cmd_<COMMAND, '-' as '_'>.cpp.
function(vita_tool command)
  string(REPLACE "-" "_" stem ${command})
  set(target vita_tool_${stem})
  add_executable(${target} src/cmd_${stem}.cpp)
  set_target_properties(${target} PROPERTIES OUTPUT_NAME vita-${command})
  target_compile_options(${target} PRIVATE ${VITA_WARNINGS})
  target_link_libraries(${target} PRIVATE vita_tool_main vita_cli ${ARGN})
  install(TARGETS ${target} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  add_dependencies(vita_tools ${target})
endfunction()

vita_tool(export)
vita_tool(moderate vita::testing)
vita_tool(say)
vita_tool(simulate)
vita_tool(transcribe)
vita_tool(train-policy vita_dqn)
vita_tool(rupture-data vita_rupture)
vita_tool(train-rupture vita_rupture vita_seqnn)

# vita face: the chain of plugins in a pipeline; sensor.camera times a video's frames.
vita_tool(face)
