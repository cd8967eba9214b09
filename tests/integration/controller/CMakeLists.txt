# tank-controller on vcan0 against a python-can fake rig (label "vcan": run inside
# scripts/vcan-sandbox -- ctest --test-dir BUILD -L vcan -R controller).
get_filename_component(TANK_REPO_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../.. ABSOLUTE)
add_test(NAME controller_vcan
         COMMAND ${TANK_VENV_PYTHON} -m pytest -q -p no:cacheprovider
                 ${CMAKE_CURRENT_SOURCE_DIR}/test_controller_vcan.py)
set_tests_properties(controller_vcan PROPERTIES LABELS vcan TIMEOUT 300
                     ENVIRONMENT "TANK_CONTROLLER_BIN=$<TARGET_FILE:tank-controller>;TANK_BUS_BIN=$<TARGET_FILE:tank-bus>;TANK_BUILD_DIR=${CMAKE_BINARY_DIR};TANK_DBC=${TANK_REPO_DIR}/protocol/tank_rig.dbc")

# tank-controller with rig.profile = cia401 against the Python canopen stack playing the CiA 401 module.
add_test(NAME controller_canopen_vcan
         COMMAND ${TANK_VENV_PYTHON} -m pytest -q -p no:cacheprovider
                 ${CMAKE_CURRENT_SOURCE_DIR}/test_canopen_vcan.py)
set_tests_properties(controller_canopen_vcan PROPERTIES LABELS vcan TIMEOUT 300
                     ENVIRONMENT "TANK_CONTROLLER_BIN=$<TARGET_FILE:tank-controller>;TANK_BUILD_DIR=${CMAKE_BINARY_DIR};TANK_DBC=${TANK_REPO_DIR}/protocol/tank_rig.dbc")
