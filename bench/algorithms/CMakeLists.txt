# Benchmark of the algorithm libraries: a C binary (figures only, not a test) and a script that runs it next
# to fuzzylite and scikit-fuzzy on the same input vectors. Run: cmake --build BUILD --target bench_algorithms_run
add_executable(bench_algorithms bench_algorithms.c)
target_link_libraries(bench_algorithms PRIVATE tank_algorithms)
tank_strict(bench_algorithms)

add_custom_target(bench_algorithms_run
  COMMAND ${TANK_VENV_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/run_bench.py
          --bench-bin $<TARGET_FILE:bench_algorithms>
          --fis ${CMAKE_CURRENT_SOURCE_DIR}/../../controller/fis/fuzzy_pid.fis
  DEPENDS bench_algorithms
  USES_TERMINAL
  COMMENT "PID / fuzzy PID step cost; fuzzy engine vs fuzzylite vs scikit-fuzzy")
