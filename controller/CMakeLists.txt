add_subdirectory(algorithms)

# The controller logic: supervisor (state machine, watchdogs, interlocks), the control period and the
# key table. No sockets, no clocks: main.c wires those.
add_library(tank_controller STATIC controller.c controller_config.c controller_node.c supervisor.c canopen_master.c vendor_io.c
                                  pump_curve.c
                                  level_monitor.c)
target_include_directories(tank_controller PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(tank_controller PRIVATE TANK_DEFAULT_FIS="controller/fis/fuzzy_pid.fis")
target_link_libraries(tank_controller PUBLIC tank_common tank_algorithms tank_protocol ${MATH_LIB})
tank_strict(tank_controller)

# A relative fuzzy.fis that is not found from the working directory is looked up in the source tree.
get_filename_component(TANK_REPO_DIR ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)
add_executable(tank-controller main.c)
target_compile_definitions(tank-controller PRIVATE TANK_SOURCE_DIR="${TANK_REPO_DIR}")
target_link_libraries(tank-controller PRIVATE tank_controller tank_protocol tank_lcmtypes)
tank_strict(tank-controller)
