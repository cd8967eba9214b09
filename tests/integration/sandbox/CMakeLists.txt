# Tests of scripts/vcan-sandbox.
#   label "sandbox": run on the host and boot the sandbox themselves (ctest -L sandbox);
#   label "vcan": run inside it like every bus test (scripts/vcan-sandbox -- ctest -L vcan).
set(TANK_SANDBOX ${CMAKE_SOURCE_DIR}/scripts/vcan-sandbox)
set(SANDBOX_SELFTEST ${CMAKE_CURRENT_SOURCE_DIR}/sandbox_selftest.py)

# Each case boots the guest once (~1 s); the first one to run may also fetch and test the kernel (~30 s).
foreach(case false exit7 signal timeout timeout_sigterm own_124 output streaming dev_stdout daemon cwd_env
             stdin_closed mode_line bad_usage boot_failure setup_failure nested native guest)
  add_test(NAME sandbox_${case}
           COMMAND ${Python3_EXECUTABLE} ${SANDBOX_SELFTEST} ${TANK_SANDBOX} ${case}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(sandbox_${case} PROPERTIES LABELS sandbox TIMEOUT 300)
endforeach()

# The same contract for the QEMU guest (--kernel qemu, docs/sandbox.md), whose boot takes 5-15 s on a busy
# machine: the cases whose host-side code differs from UML's (exit status, timeout, exact and streamed output
# through 9p, environment, closed stdin, boot and setup failures, nesting) and what the guest is for (guest: two
# CPUs, Debian's kernel, vcan0 and LCM inside). The guest-side code (guest-init) is UML's, which the cases above
# test in full. The first to run may fetch the kernel (~20 s). RUN_SERIAL: one QEMU guest at a time.
# Label "qemu": all of them run with the realtime lane (scripts/test --realtime-lane), which is where the guest is
# used; the default run (CI) takes the slice not labelled "qemu_extra" (exit status, timeout, output, the guest),
# about a minute instead of four.
foreach(case exit7 timeout output guest streaming cwd_env stdin_closed mode_line boot_failure setup_failure
             nested)
  add_test(NAME sandbox_qemu_${case}
           COMMAND ${Python3_EXECUTABLE} ${SANDBOX_SELFTEST} --kernel qemu ${TANK_SANDBOX} ${case}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(sandbox_qemu_${case} PROPERTIES LABELS "sandbox;qemu" TIMEOUT 300 RUN_SERIAL TRUE)
endforeach()
foreach(case streaming cwd_env stdin_closed mode_line boot_failure setup_failure nested)
  set_tests_properties(sandbox_qemu_${case} PROPERTIES LABELS "sandbox;qemu;qemu_extra")
endforeach()

# Downloads Debian sid's user-mode-linux (~50 MB) into an empty cache twice at once: the one test of the cache
# lock and the apt path, which normal runs only take on a machine's first use.
add_test(NAME sandbox_fetch COMMAND ${Python3_EXECUTABLE} ${SANDBOX_SELFTEST} ${TANK_SANDBOX} fetch
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(sandbox_fetch PROPERTIES LABELS sandbox TIMEOUT 600)
# The QEMU kernel's first use: Debian's linux-image-amd64 (~70 MB) into an empty cache, then a run offline.
add_test(NAME sandbox_qemu_fetch COMMAND ${Python3_EXECUTABLE} ${SANDBOX_SELFTEST} --kernel qemu ${TANK_SANDBOX}
                                         qemu_fetch
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(sandbox_qemu_fetch PROPERTIES LABELS "sandbox;qemu;qemu_extra" TIMEOUT 600 RUN_SERIAL TRUE)

add_test(NAME sandbox_vcan_candump COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/vcan_candump.sh
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
add_test(NAME sandbox_vcan_lcm COMMAND ${TANK_VENV_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/vcan_lcm.py
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(sandbox_vcan_candump sandbox_vcan_lcm PROPERTIES LABELS vcan TIMEOUT 60)
