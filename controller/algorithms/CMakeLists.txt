# Pure control algorithms: PID, Mamdani fuzzy engine, MATLAB .fis loader, fuzzy-eval tool, fuzzy PID.
add_library(tank_algorithms STATIC pid.c fuzzy.c fis.c fuzzy_eval.c fuzzy_pid.c relay_tune.c gain_schedule.c)
target_include_directories(tank_algorithms PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# tank_common for tank_lines, the line reader the .fis loader shares with the configuration files.
target_link_libraries(tank_algorithms PUBLIC tank_common ${MATH_LIB})
tank_strict(tank_algorithms)
