# The learned policy; its network and model files are vita_dqn (plugins/support/dqn).
vita_add_plugin(NAME policy.dqn SOURCES dqn_policy.cpp LIBRARIES vita_dqn vita_atomic_file)
