# CMocka tests of plant_emulator/model (tank_model).
add_executable(test_tank_model test_tank_model.c)
target_include_directories(test_tank_model PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(test_tank_model PRIVATE tank_plant_model tank_analysis PkgConfig::CMOCKA)
tank_strict(test_tank_model)
add_test(NAME tank_model COMMAND test_tank_model)
set_tests_properties(tank_model PROPERTIES LABELS "unit" TIMEOUT 300)

add_executable(test_tank_linearize test_tank_linearize.c)
target_include_directories(test_tank_linearize PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(test_tank_linearize PRIVATE tank_plant_model tank_analysis PkgConfig::CMOCKA)
tank_strict(test_tank_linearize)
add_test(NAME tank_linearize COMMAND test_tank_linearize)
set_tests_properties(tank_linearize PROPERTIES LABELS "unit")
