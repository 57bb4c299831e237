vita_add_plugin(NAME policy.random SOURCES random_policy.cpp)
