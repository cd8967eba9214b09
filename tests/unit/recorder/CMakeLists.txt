# tank-record's formats: candump -L lines, LCM datagrams and log events, udpm URLs.
add_executable(test_tank_record test_tank_record.c)
target_link_libraries(test_tank_record PRIVATE tank_recorder PkgConfig::CMOCKA)
tank_strict(test_tank_record)
add_test(NAME recorder.formats COMMAND test_tank_record)
set_tests_properties(recorder.formats PROPERTIES LABELS unit)
