# bench-plant-model: figures for the tank_model integrators (run through bench/plant/run_bench.py,
# which adds scipy's solve_ivp on the same ODE and input). Not a test.
add_executable(bench-plant-model bench_plant_model.c)
target_link_libraries(bench-plant-model PRIVATE tank_plant_model)
tank_strict(bench-plant-model)
# The bench script's own check (its scipy model against the C reference); not a timing.
add_test(NAME plant_model_bench_script
         COMMAND ${TANK_VENV_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_run_bench.py)
set_tests_properties(plant_model_bench_script PROPERTIES LABELS "unit" TIMEOUT 300
                     ENVIRONMENT "BENCH_PLANT_MODEL=$<TARGET_FILE:bench-plant-model>;TANK_PLANT_BIN=$<TARGET_FILE:tank-plant>")
