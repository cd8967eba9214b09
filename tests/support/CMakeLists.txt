# Test support: tank_analysis (the model's equations, Jacobians and steady states for the tests), on the
# model library's internal headers. Not part of any process.
add_library(tank_analysis STATIC tank_analysis.c)
target_include_directories(tank_analysis PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tank_analysis PUBLIC tank_plant_model ${MATH_LIB})
tank_strict(tank_analysis)

# alloc_counter: counting allocators for the no-allocation-after-start-up tests. An object library, so its
# malloc replaces the C library's in the test executable that links it.
add_library(alloc_counter OBJECT alloc_counter.c)
target_include_directories(alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
tank_strict(alloc_counter)

# rig_loop: the controller-level closed loop (controller_t + tank_model in lockstep on a recording bus) of
# the controller tests; fails through CMocka, so only CMocka tests link it.
add_library(rig_loop STATIC rig_loop.c)
target_include_directories(rig_loop PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rig_loop PUBLIC tank_controller tank_plant_model tank_analysis PkgConfig::CMOCKA)
tank_strict(rig_loop)

# plant_fake: the fake bus, telemetry and clock of the in-process plant_runner tests (plant and FMU); fails
# through CMocka, so only CMocka tests link it.
add_library(plant_fake STATIC plant_fake.c)
target_include_directories(plant_fake PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(plant_fake PUBLIC tank_plant PkgConfig::CMOCKA)
tank_strict(plant_fake)

# supervisor_fixture: the supervisor configuration shared by test_supervisor and test_vendor_io.
add_library(supervisor_fixture STATIC supervisor_fixture.c)
target_include_directories(supervisor_fixture PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(supervisor_fixture PUBLIC tank_controller)
tank_strict(supervisor_fixture)
