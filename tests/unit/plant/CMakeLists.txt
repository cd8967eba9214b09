# CMocka tests of the plant emulator's libraries (label "unit").
function(tank_plant_unit_test name)
  add_executable(${name} ${name}.c)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(${name} PRIVATE tank_plant PkgConfig::CMOCKA ${MATH_LIB})
  tank_strict(${name})
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS unit)
endfunction()

tank_plant_unit_test(test_level_sensor)
tank_plant_unit_test(test_level_switch)
tank_plant_unit_test(test_pump_node)
tank_plant_unit_test(test_plant_nmt)
tank_plant_unit_test(test_plant_csv)
tank_plant_unit_test(test_plant_runner)
tank_plant_unit_test(test_plant_config)
tank_plant_unit_test(test_cia401_node)

# `tank-plant simulate` against scipy's solve_ivp, and its CSV errors (pytest in the project venv).
add_test(NAME test_plant_simulate_scipy
         COMMAND ${TANK_VENV_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_simulate_scipy.py)
set_tests_properties(test_plant_simulate_scipy PROPERTIES LABELS unit
                     ENVIRONMENT "TANK_PLANT_BIN=$<TARGET_FILE:tank-plant>")

# docs/config-plant.md is generated from the key table; this fails when the committed copy is stale.
add_test(NAME test_plant_config_doc
         COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:tank-plant> -DDOC=${PROJECT_SOURCE_DIR}/docs/config-plant.md
                 -DOUT=${CMAKE_CURRENT_BINARY_DIR}/config-plant.generated.md -P
                 ${PROJECT_SOURCE_DIR}/cmake/check_config_doc.cmake)
set_tests_properties(test_plant_config_doc PROPERTIES LABELS unit)
# The runner's loop is proved allocation-free with counting allocators.
target_link_libraries(test_plant_runner PRIVATE alloc_counter plant_fake)
