vita_add_plugin(NAME sensor.simulated_coachee SOURCES simulated_coachee.cpp persona.cpp
                LIBRARIES vita_toml_read)
