foreach(name supervisor controller controller_node level_monitor pump_curve)
  add_executable(test_${name} test_${name}.c)
  target_link_libraries(test_${name} PRIVATE tank_controller PkgConfig::CMOCKA)
  tank_strict(test_${name})
  add_test(NAME controller.${name} COMMAND test_${name})
  set_tests_properties(controller.${name} PROPERTIES LABELS unit)
endforeach()
target_link_libraries(test_supervisor PRIVATE supervisor_fixture)
get_filename_component(TANK_REPO_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../.. ABSOLUTE)
# The node's periods are proved allocation-free with counting allocators.
target_link_libraries(test_controller_node PRIVATE alloc_counter)
foreach(name controller controller_node)
  target_compile_definitions(test_${name} PRIVATE TEST_FIS_PATH="${TANK_REPO_DIR}/controller/fis/fuzzy_pid.fis")
endforeach()
target_compile_definitions(test_controller PRIVATE TEST_REPO_DIR="${TANK_REPO_DIR}")
# The closed-loop tests run the controller against the plant emulator's model.
target_link_libraries(test_controller PRIVATE tank_plant_model)

# Setpoint weight b < 1: the real controller_t against the real nonlinear plant (tank_model, CVODE), in
# the closed loop of tests/support/rig_loop (also used by test_autotune and test_controller_design).
add_executable(test_pid_setpoint_weight test_pid_setpoint_weight.c)
target_link_libraries(test_pid_setpoint_weight PRIVATE rig_loop PkgConfig::CMOCKA)
target_compile_definitions(test_pid_setpoint_weight
                           PRIVATE TEST_FIS_PATH="${TANK_REPO_DIR}/controller/fis/fuzzy_pid.fis")
tank_strict(test_pid_setpoint_weight)
add_test(NAME controller.pid_setpoint_weight COMMAND test_pid_setpoint_weight)
set_tests_properties(controller.pid_setpoint_weight PROPERTIES LABELS unit TIMEOUT 300)

# docs/config-controller.md is generated from the key table: fail when the committed file is stale
# (regenerate with: build/bin/tank-controller --help-config > docs/config-controller.md).
add_test(NAME controller.config_doc
         COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:tank-controller> -DDOC=${TANK_REPO_DIR}/docs/config-controller.md
                 -DOUT=${CMAKE_CURRENT_BINARY_DIR}/config-controller.generated.md -P
                 ${PROJECT_SOURCE_DIR}/cmake/check_config_doc.cmake)
set_tests_properties(controller.config_doc PROPERTIES LABELS unit)

# The command line without a bus: usage errors and the help texts (exit status 0 or 2, contracts.md).
add_test(NAME controller.cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh $<TARGET_FILE:tank-controller>
                                     ${TANK_REPO_DIR}/controller/fis/fuzzy_pid.fis)
set_tests_properties(controller.cli PROPERTIES LABELS unit)

# CTRL_FAULT_* bits as compiled from the LCM constants (the .lcm file and the docs table:
# tests/python/protocol/test_generated_sources.py).
add_executable(test_fault_bits test_fault_bits.c)
target_link_libraries(test_fault_bits PRIVATE tank_controller PkgConfig::CMOCKA)
tank_strict(test_fault_bits)
add_test(NAME controller.fault_bits COMMAND test_fault_bits)
set_tests_properties(controller.fault_bits PROPERTIES LABELS unit)

# Relay autotuning and manual mode: the real controller_t against the real plant model, Ku/Tu against the
# describing-function prediction from the linearised plant (docs/autotune.md).
add_executable(test_autotune test_autotune.c loop_design.c)
target_link_libraries(test_autotune PRIVATE rig_loop PkgConfig::CMOCKA)
target_compile_definitions(test_autotune PRIVATE TEST_FIS_PATH="${TANK_REPO_DIR}/controller/fis/fuzzy_pid.fis")
tank_strict(test_autotune)
add_test(NAME controller.autotune COMMAND test_autotune)
set_tests_properties(controller.autotune PROPERTIES LABELS unit TIMEOUT 300)

# Controller design (issue 10, sections 5 and 7): scheduled PID, feedforward and the improved fuzzy PID
# against SIMC PIDs, with the real controller_t and the real plant model; loop_design computes the
# linearisation, SIMC gains and Ms.
add_executable(test_controller_design test_controller_design.c loop_design.c)
target_link_libraries(test_controller_design PRIVATE rig_loop PkgConfig::CMOCKA)
target_compile_definitions(
  test_controller_design PRIVATE TEST_FIS_PATH="${TANK_REPO_DIR}/controller/fis/fuzzy_pid.fis"
                                 TEST_IMPROVED_FIS_PATH="${TANK_REPO_DIR}/controller/fis/fuzzy_pid_improved.fis")
tank_strict(test_controller_design)
add_test(NAME controller.design COMMAND test_controller_design)
set_tests_properties(controller.design PROPERTIES LABELS unit TIMEOUT 600)

# Issue 11, defect 1: sensors failing low, and no false trip of the plausibility checks, in the closed loop of
# tests/support/rig_loop (the real controller_t against the real plant model, nominal and off-nominal).
add_executable(test_fail_low test_fail_low.c)
target_link_libraries(test_fail_low PRIVATE rig_loop PkgConfig::CMOCKA)
target_compile_definitions(test_fail_low PRIVATE TEST_FIS_PATH="${TANK_REPO_DIR}/controller/fis/fuzzy_pid.fis")
tank_strict(test_fail_low)
add_test(NAME controller.fail_low COMMAND test_fail_low)
set_tests_properties(controller.fail_low PROPERTIES LABELS unit TIMEOUT 600)

# The CANopen CiA 401 master, alone and against the emulator's module (tank_plant's cia401_node).
add_executable(test_canopen_master test_canopen_master.c)
target_link_libraries(test_canopen_master PRIVATE tank_controller tank_plant PkgConfig::CMOCKA)
target_include_directories(test_canopen_master PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
tank_strict(test_canopen_master)
add_test(NAME controller.canopen_master COMMAND test_canopen_master)
set_tests_properties(controller.canopen_master PROPERTIES LABELS unit)

add_executable(test_vendor_io test_vendor_io.c)
target_link_libraries(test_vendor_io PRIVATE tank_controller tank_plant supervisor_fixture PkgConfig::CMOCKA)
target_include_directories(test_vendor_io PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
tank_strict(test_vendor_io)
add_test(NAME controller.vendor_io COMMAND test_vendor_io)
set_tests_properties(controller.vendor_io PROPERTIES LABELS unit)
