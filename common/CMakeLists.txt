# Process support shared by tank-controller and tank-plant: clocks/pacing and table-driven configuration.
add_library(tank_common STATIC tank_clock.c tank_error.c tank_lines.c tank_config.c tank_config_events.c tank_config_print.c
                               tank_timebase.c tank_cli.c tank_netif.c)
target_include_directories(tank_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tank_common PUBLIC PkgConfig::INIH ${MATH_LIB})
tank_strict(tank_common)
