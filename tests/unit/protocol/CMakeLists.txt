# CMocka unit tests of protocol/ (label "unit": no CAN bus needed).
foreach(name e2e rig rig_rx can_bus_event rig_tools bus_inject bus_budget signal_codec cia401_scaling)
  add_executable(test_protocol_${name} test_${name}.c)
  target_include_directories(test_protocol_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(test_protocol_${name} PRIVATE tank_protocol PkgConfig::CMOCKA)
  tank_strict(test_protocol_${name})
  add_test(NAME protocol_${name} COMMAND test_protocol_${name})
  set_tests_properties(protocol_${name} PROPERTIES LABELS unit)
endforeach()

# can_bus I/O paths against mocked system calls (ENOBUFS retries, short reads, timestamps), no bus needed.
add_executable(test_protocol_can_bus_io test_can_bus_io.c)
target_include_directories(test_protocol_can_bus_io PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(test_protocol_can_bus_io PRIVATE tank_protocol PkgConfig::CMOCKA)
target_link_options(test_protocol_can_bus_io PRIVATE -Wl,--wrap=write,--wrap=poll,--wrap=recvmsg,--wrap=recvmmsg)
tank_strict(test_protocol_can_bus_io)
add_test(NAME protocol_can_bus_io COMMAND test_protocol_can_bus_io)
set_tests_properties(protocol_can_bus_io PROPERTIES LABELS unit)
