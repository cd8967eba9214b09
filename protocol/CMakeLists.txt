# protocol/: the CAN frames (tank_rig.dbc is the single source), E2E, SocketCAN, LCM telemetry types.
#
# Generated at build time, never committed:
#   ${CMAKE_BINARY_DIR}/protocol/gen/tank_rig.{h,c}   cantools generate_c_source from tank_rig.dbc
#   ${CMAKE_BINARY_DIR}/lcmtypes/c/tankhil_*.{h,c}    lcm-gen -c from lcm/*.lcm
#   ${CMAKE_BINARY_DIR}/lcmtypes/python/tankhil/      lcm-gen -p from lcm/*.lcm

set(TANK_DBC ${CMAKE_CURRENT_SOURCE_DIR}/tank_rig.dbc)
set(TANK_RIG_GEN_DIR ${CMAKE_BINARY_DIR}/protocol/gen)

# --use-round: cantools truncates by default, so 1.23 cm^3/s would encode as raw 122 (1.22).
add_custom_command(
  OUTPUT ${TANK_RIG_GEN_DIR}/tank_rig.c ${TANK_RIG_GEN_DIR}/tank_rig.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${TANK_RIG_GEN_DIR}
  COMMAND ${TANK_VENV_PYTHON} -m cantools generate_c_source ${TANK_DBC} --database-name tank_rig --use-round
          -o ${TANK_RIG_GEN_DIR}
  DEPENDS ${TANK_DBC}
  COMMENT "cantools: generating C from tank_rig.dbc"
  VERBATIM)

# Not our code: built without the strict warning set.
add_library(tank_rig_gen STATIC ${TANK_RIG_GEN_DIR}/tank_rig.c)
target_include_directories(tank_rig_gen SYSTEM PUBLIC ${TANK_RIG_GEN_DIR})
target_link_libraries(tank_rig_gen PUBLIC ${MATH_LIB})

# LCM types. lcm-gen does not create its output folders.
file(GLOB TANK_LCM_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lcm/*.lcm)
set(TANK_LCM_C_DIR ${CMAKE_BINARY_DIR}/lcmtypes/c)
set(TANK_LCM_PY_DIR ${CMAKE_BINARY_DIR}/lcmtypes/python)
set(TANK_LCM_C_SOURCES "")
set(TANK_LCM_PY_OUTPUTS "")
foreach(lcm_file ${TANK_LCM_FILES})
  get_filename_component(lcm_type ${lcm_file} NAME_WE)
  list(APPEND TANK_LCM_C_SOURCES ${TANK_LCM_C_DIR}/tankhil_${lcm_type}.c)
  list(APPEND TANK_LCM_C_HEADERS ${TANK_LCM_C_DIR}/tankhil_${lcm_type}.h)
  list(APPEND TANK_LCM_PY_OUTPUTS ${TANK_LCM_PY_DIR}/tankhil/${lcm_type}.py)
endforeach()

add_custom_command(
  OUTPUT ${TANK_LCM_C_SOURCES} ${TANK_LCM_C_HEADERS}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${TANK_LCM_C_DIR}
  COMMAND ${LCM_GEN} -c --c-cpath ${TANK_LCM_C_DIR} --c-hpath ${TANK_LCM_C_DIR} ${TANK_LCM_FILES}
  DEPENDS ${TANK_LCM_FILES}
  COMMENT "lcm-gen: C types into lcmtypes/c"
  VERBATIM)
add_custom_command(
  OUTPUT ${TANK_LCM_PY_OUTPUTS} ${TANK_LCM_PY_DIR}/tankhil/__init__.py
  COMMAND ${CMAKE_COMMAND} -E make_directory ${TANK_LCM_PY_DIR}
  COMMAND ${LCM_GEN} -p --ppath ${TANK_LCM_PY_DIR} ${TANK_LCM_FILES}
  DEPENDS ${TANK_LCM_FILES}
  COMMENT "lcm-gen: Python package tankhil into lcmtypes/python"
  VERBATIM)
add_custom_target(tank_lcmtypes_python ALL DEPENDS ${TANK_LCM_PY_OUTPUTS})

add_library(tank_lcmtypes STATIC ${TANK_LCM_C_SOURCES})
target_include_directories(tank_lcmtypes SYSTEM PUBLIC ${TANK_LCM_C_DIR})
# The exported target of the LCM wheel has no namespace: `lcm` is liblcm.so in the venv. CMake puts its folder in
# the build RPATH of every executable that links it, so nothing needs LD_LIBRARY_PATH.
target_link_libraries(tank_lcmtypes PUBLIC lcm)

add_library(tank_protocol STATIC e2e.c rig.c can_bus.c rig_telemetry.c rig_text.c candump_log.c)
target_include_directories(tank_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tank_protocol PUBLIC tank_rig_gen tank_lcmtypes)
tank_strict(tank_protocol)

add_executable(tank-bus tank_bus_main.c)
target_link_libraries(tank-bus PRIVATE tank_protocol)
tank_strict(tank-bus)


# libFuzzer needs clang; scripts/fuzz configures a clang build directory of its own.

# libFuzzer needs clang; scripts/fuzz configures a clang build directory of its own.
if(CMAKE_C_COMPILER_ID MATCHES "Clang")
  add_subdirectory(fuzz)
endif()
