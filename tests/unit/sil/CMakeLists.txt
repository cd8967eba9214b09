# The in-memory bus of tank-sil: queue order, filters, overflow, no allocation.
add_executable(test_sil_bus test_sil_bus.c)
target_link_libraries(test_sil_bus PRIVATE tank_sil alloc_counter PkgConfig::CMOCKA)
tank_strict(test_sil_bus)
add_test(NAME sil.bus COMMAND test_sil_bus)
set_tests_properties(sil.bus PROPERTIES LABELS unit)
