# CMocka unit tests of controller/algorithms (label "unit"). The closed-loop test integrates a fake plant
# (tank_sim.c, RK4) inside the test process.
set(TANK_ALG_FIS_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../../../controller/fis")
function(tank_algorithms_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tank_algorithms PkgConfig::CMOCKA ${MATH_LIB})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_compile_definitions(${name} PRIVATE TANK_FIS_DIR="${TANK_ALG_FIS_DIR}")
  tank_strict(${name})
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS unit)
endfunction()

tank_algorithms_test(test_alg_pid test_pid.c)
tank_algorithms_test(test_alg_fuzzy test_fuzzy.c)
tank_algorithms_test(test_alg_fis test_fis.c)
tank_algorithms_test(test_alg_fuzzy_eval test_fuzzy_eval.c)
tank_algorithms_test(test_alg_fuzzy_pid test_fuzzy_pid.c)
tank_algorithms_test(test_alg_closed_loop test_closed_loop.c tank_sim.c)
