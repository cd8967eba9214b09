# tank-plant on vcan0 (label "vcan": run inside scripts/vcan-sandbox -- ctest -L vcan -R plant).
add_test(NAME plant_vcan
         COMMAND ${TANK_VENV_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_plant_vcan.py)
set_tests_properties(plant_vcan PROPERTIES LABELS vcan TIMEOUT 300
                     ENVIRONMENT "TANK_PLANT_BIN=$<TARGET_FILE:tank-plant>;TANK_BUILD_DIR=${CMAKE_BINARY_DIR};TANK_DBC=${CMAKE_SOURCE_DIR}/protocol/tank_rig.dbc")
