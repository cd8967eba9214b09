add_subdirectory(algorithms)
add_subdirectory(plant)
