# Test programs stay out of build/bin, which holds only what a user runs.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests/bin)
# Unit tests (CMocka, CTest label "unit") run on any host; tests labelled "vcan" need a CAN bus and run
# inside scripts/vcan-sandbox; tests labelled "sandbox" boot the sandbox themselves. scripts/test runs all three.
add_subdirectory(support)
add_subdirectory(unit/common)
add_subdirectory(unit/protocol)
add_subdirectory(unit/algorithms)
add_subdirectory(unit/controller)
add_subdirectory(unit/plant_model)
add_subdirectory(unit/plant)
add_subdirectory(unit/fmu)
add_subdirectory(fmu)
add_subdirectory(unit/sil)
add_subdirectory(unit/recorder)
add_subdirectory(integration/sandbox)
add_subdirectory(integration/protocol)
add_subdirectory(integration/plant)
add_subdirectory(integration/controller)
