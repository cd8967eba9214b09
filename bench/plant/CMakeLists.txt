# bench-plant-model: figures for the tank_model integrators (run through bench/plant/run_bench.py,
# which adds scipy's solve_ivp on the same ODE and input). Not a test.
add_executable(bench-plant-model bench_plant_model.c)
target_link_libraries(bench-plant-model PRIVATE tank_plant_model)
tank_strict(bench-plant-model)
