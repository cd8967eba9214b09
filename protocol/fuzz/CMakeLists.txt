# libFuzzer targets (clang only; scripts/fuzz configures a clang build and runs them for a bounded time).
# The library sources are compiled into each target so that libFuzzer's coverage instrumentation sees them.
set(TANK_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)

add_executable(fuzz_rig_rx fuzz_rig_rx.c ../e2e.c ../rig.c ../rig_rx.c ../rig_text.c
                           ${TANK_RIG_GEN_DIR}/tank_rig.c)
target_include_directories(fuzz_rig_rx PRIVATE .. ${TANK_RIG_GEN_DIR})
target_link_libraries(fuzz_rig_rx PRIVATE ${MATH_LIB})

add_executable(fuzz_candump_log fuzz_candump_log.c ../candump_log.c ../../common/tank_error.c)
target_include_directories(fuzz_candump_log PRIVATE .. ../../common)

# Coverage twins: the same harness with source-based coverage, run once over the corpus by scripts/fuzz to
# report line coverage of the protocol sources.
add_executable(fuzz_rig_rx_cov fuzz_rig_rx.c ../e2e.c ../rig.c ../rig_rx.c ../rig_text.c
                               ${TANK_RIG_GEN_DIR}/tank_rig.c)
target_include_directories(fuzz_rig_rx_cov PRIVATE .. ${TANK_RIG_GEN_DIR})
target_link_libraries(fuzz_rig_rx_cov PRIVATE ${MATH_LIB})
add_executable(fuzz_candump_log_cov fuzz_candump_log.c ../candump_log.c ../../common/tank_error.c)
target_include_directories(fuzz_candump_log_cov PRIVATE .. ../../common)

set(TANK_FUZZ_COV_FLAGS -fsanitize=fuzzer -fprofile-instr-generate -fcoverage-mapping)
foreach(target fuzz_rig_rx fuzz_candump_log fuzz_rig_rx_cov fuzz_candump_log_cov)
  if(target MATCHES "_cov$")
    target_compile_options(${target} PRIVATE ${TANK_FUZZ_COV_FLAGS})
    target_link_options(${target} PRIVATE ${TANK_FUZZ_COV_FLAGS})
  else()
    target_compile_options(${target} PRIVATE ${TANK_FUZZ_FLAGS})
    target_link_options(${target} PRIVATE ${TANK_FUZZ_FLAGS})
  endif()
  tank_strict(${target})
endforeach()
# The cantools output is not ours: no strict warnings for it, here as in tank_rig_gen.
set_source_files_properties(${TANK_RIG_GEN_DIR}/tank_rig.c PROPERTIES COMPILE_OPTIONS -w)
