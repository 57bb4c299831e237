# Libraries below both the core and the plugins: each needs only third-party packages and
# the standard library, never vita_core or the SDK, so either side may link it.
add_subdirectory(toml_read)
add_subdirectory(atomic_file)
