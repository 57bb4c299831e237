vita_add_plugin(NAME utility.echo_canceller SOURCES echo_canceller.cpp LIBRARIES vita_audio)
