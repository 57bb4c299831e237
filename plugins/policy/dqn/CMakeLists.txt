# The learned policy; its network and model files are vita_dqn (plugins/support/dqn).
vita_add_plugin(NAME policy.dqn SOURCES dqn_policy.cpp LIBRARIES vita_dqn)

# tests/policy (test_policy) exercises the library directly. That target is created after
# the plugins, so the link is added once the whole project has been read.
function(vita_dqn_link_tests)
  if(TARGET test_policy)
    target_link_libraries(test_policy PRIVATE vita_dqn)
    add_dependencies(test_policy vita_plugin_policy_dqn vita_plugin_policy_scripted)
    # test_session_transitions trains from records of real `vita run` sessions of
    # configs/pipelines/vita-prescripted.toml, so its plugins must be built too.
    foreach(plugin utility_session language_template moderation_local sensor_console actuator_console)
      if(TARGET vita_plugin_${plugin})
        add_dependencies(test_policy vita_plugin_${plugin})
      endif()
    endforeach()
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL vita_dqn_link_tests)
