# Tests of protocol/ on a real SocketCAN bus (label "vcan"): run them inside scripts/vcan-sandbox, e.g.
#   scripts/vcan-sandbox -- ctest --test-dir build -L vcan -R protocol
add_executable(test_protocol_can_bus_vcan test_can_bus_vcan.c)
target_include_directories(test_protocol_can_bus_vcan PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../unit)
target_link_libraries(test_protocol_can_bus_vcan PRIVATE tank_protocol PkgConfig::CMOCKA)
tank_strict(test_protocol_can_bus_vcan)
add_test(NAME protocol_vcan_can_bus COMMAND test_protocol_can_bus_vcan)
set_tests_properties(protocol_vcan_can_bus PROPERTIES LABELS vcan TIMEOUT 60 RESOURCE_LOCK vcan0)

add_test(NAME protocol_vcan_tank_bus
         COMMAND ${TANK_VENV_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_tank_bus_vcan.py)
set_tests_properties(protocol_vcan_tank_bus PROPERTIES LABELS vcan TIMEOUT 120 RESOURCE_LOCK vcan0
                     ENVIRONMENT "TANK_BUILD_DIR=${CMAKE_BINARY_DIR}")
