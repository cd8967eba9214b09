add_subdirectory(model)

# The emulated rig nodes and the runner that ties them to the model, the bus and the clock.
add_library(tank_plant STATIC
  cia401_node.c
  vendor_node.c
  level_sensor.c
  level_switch.c
  pump_node.c
  plant_nmt.c
  plant_csv.c
  plant_config.c
  plant_runner.c
  plant_simulate.c
  plant_linearize.c
)
target_include_directories(tank_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tank_plant PUBLIC tank_plant_model tank_fmu_host tank_common tank_protocol ${MATH_LIB})
tank_strict(tank_plant)

add_executable(tank-plant main.c)
target_link_libraries(tank-plant PRIVATE tank_plant)
tank_strict(tank-plant)
