# Pure control algorithms: PID, Mamdani fuzzy engine, MATLAB .fis loader, fuzzy-eval tool, fuzzy PID.
add_library(tank_algorithms STATIC pid.c fuzzy.c fis.c fuzzy_eval.c fuzzy_pid.c)
target_include_directories(tank_algorithms PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tank_algorithms PUBLIC ${MATH_LIB})
tank_strict(tank_algorithms)
