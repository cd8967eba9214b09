# CMocka unit tests of protocol/ (label "unit": no CAN bus needed).
foreach(name e2e rig rig_rx can_bus_event rig_tools)
  add_executable(test_protocol_${name} test_${name}.c)
  target_include_directories(test_protocol_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(test_protocol_${name} PRIVATE tank_protocol PkgConfig::CMOCKA)
  tank_strict(test_protocol_${name})
  add_test(NAME protocol_${name} COMMAND test_protocol_${name})
  set_tests_properties(protocol_${name} PROPERTIES LABELS unit)
endforeach()
