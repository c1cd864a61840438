add_subdirectory(core)
add_subdirectory(io)
add_subdirectory(metrics)
add_subdirectory(data)
