# vita_dqn: the Q-network, learning and model-file code, shared by the policy.dqn plugin and
# `vita train-policy` so that the command writes exactly the files the plugin reads.
file(GLOB vita_dqn_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(vita_dqn STATIC ${vita_dqn_sources})
target_include_directories(vita_dqn PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(vita_dqn PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_dqn PUBLIC vita::sdk PRIVATE vita_atomic_file)
set_target_properties(vita_dqn PROPERTIES POSITION_INDEPENDENT_CODE ON)
