# CMocka tests of the coupled-tank FMU (fmu/), and the FMU's dynamic section.
add_executable(test_fmu test_fmu.c)
target_include_directories(test_fmu PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(test_fmu PRIVATE tank_fmu PkgConfig::CMOCKA)
tank_strict(test_fmu)
add_test(NAME fmu_api COMMAND test_fmu)
set_tests_properties(fmu_api PROPERTIES LABELS "unit" TIMEOUT 300)

# A sanitizer build links libasan into every shared object, so only the normal build can show the FMU needs
# nothing beyond libc and libm.
if(NOT TANK_SANITIZE)
  find_program(READELF readelf REQUIRED)
  foreach(v 2 3)
    add_test(NAME fmu_needed_fmi${v}
             COMMAND ${CMAKE_COMMAND} -DREADELF=${READELF} -DSO=$<TARGET_FILE:coupled_tanks_fmi${v}>
                     -P ${CMAKE_CURRENT_SOURCE_DIR}/check_needed.cmake)
    set_tests_properties(fmu_needed_fmi${v} PROPERTIES LABELS "unit")
  endforeach()
endif()

# plant_runner with model.kind = fmu: our FMI 2.0 FMU and the three-tank FMI 3.0 test plant (tests/fmu).
add_executable(test_fmu_runner test_fmu_runner.c)
target_include_directories(test_fmu_runner PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(test_fmu_runner PRIVATE tank_plant plant_fake PkgConfig::CMOCKA ${MATH_LIB})
target_compile_definitions(test_fmu_runner PRIVATE TANK_TEST_OUR_FMU="${CMAKE_BINARY_DIR}/fmu/coupled_tanks.fmu"
                           TANK_TEST_THREE_TANKS_FMU="${CMAKE_BINARY_DIR}/tests/fmu/three_tanks.fmu")
add_dependencies(test_fmu_runner coupled_tanks_fmi2_fmu three_tanks_fmu)
tank_strict(test_fmu_runner)
add_test(NAME fmu_runner COMMAND test_fmu_runner)
set_tests_properties(fmu_runner PROPERTIES LABELS "unit" TIMEOUT 300)
