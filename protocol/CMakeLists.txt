# protocol/: the CAN frames (tank_rig.dbc is the single source), E2E, SocketCAN, LCM telemetry types.
#
# Generated at build time, never committed:
#   ${CMAKE_BINARY_DIR}/protocol/gen/tank_rig.{h,c}   cantools generate_c_source from tank_rig.dbc
#   ${CMAKE_BINARY_DIR}/protocol/gen/tank_rig_allowed.h   tools/dbc_allowed.py: allowed values, for messages
#   ${CMAKE_BINARY_DIR}/protocol/gen/tank_rig_layout.h    tools/dbc_layout.py: VERSION and layout hash (NODE_INFO)
#   ${CMAKE_BINARY_DIR}/lcmtypes/c/tankhil_*.{h,c}    lcm-gen -c from lcm/*.lcm
#   ${CMAKE_BINARY_DIR}/lcmtypes/python/tankhil/      lcm-gen -p from lcm/*.lcm
#   ${CMAKE_BINARY_DIR}/protocol/channels/tank_channels.h   at configure time from lcm/channels.json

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

# What rig_encode accepts per signal, as text for its error messages (the values live only in the DBC).
add_custom_command(
  OUTPUT ${TANK_RIG_GEN_DIR}/tank_rig_allowed.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${TANK_RIG_GEN_DIR}
  COMMAND ${TANK_VENV_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/tools/dbc_allowed.py ${TANK_DBC}
          ${TANK_RIG_GEN_DIR}/tank_rig_allowed.h
  DEPENDS ${TANK_DBC} ${CMAKE_CURRENT_SOURCE_DIR}/tools/dbc_allowed.py
  COMMENT "dbc_allowed.py: allowed values of every signal of tank_rig.dbc"
  VERBATIM)

# What every node announces in NODE_INFO: the DBC's VERSION and a hash of its frame layout.
add_custom_command(
  OUTPUT ${TANK_RIG_GEN_DIR}/tank_rig_layout.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${TANK_RIG_GEN_DIR}
  COMMAND ${TANK_VENV_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/tools/dbc_layout.py ${TANK_DBC}
          ${TANK_RIG_GEN_DIR}/tank_rig_layout.h
  DEPENDS ${TANK_DBC} ${CMAKE_CURRENT_SOURCE_DIR}/tools/dbc_layout.py
  COMMENT "dbc_layout.py: VERSION and frame-layout hash of tank_rig.dbc"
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

# LCM channel names: lcm/channels.json is their one home (hiltools reads it too). Each key becomes
# TANK_CHANNEL_<KEY>, a string literal so that help texts can concatenate it. Written at configure time;
# CMAKE_CONFIGURE_DEPENDS re-runs the configure step when the JSON changes.
set(TANK_CHANNELS_JSON ${CMAKE_CURRENT_SOURCE_DIR}/lcm/channels.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${TANK_CHANNELS_JSON})
file(READ ${TANK_CHANNELS_JSON} tank_channels_json)
string(JSON tank_channels_n ERROR_VARIABLE tank_channels_err LENGTH "${tank_channels_json}")
if(tank_channels_err)
  message(FATAL_ERROR "${TANK_CHANNELS_JSON}: not a JSON object: ${tank_channels_err}")
endif()
set(tank_channels_h "/* Generated by protocol/CMakeLists.txt from protocol/lcm/channels.json: do not edit. */\n")
string(APPEND tank_channels_h "#ifndef TANK_CHANNELS_H\n#define TANK_CHANNELS_H\n\n")
math(EXPR tank_channels_last "${tank_channels_n} - 1")
foreach(i RANGE ${tank_channels_last})
  string(JSON key MEMBER "${tank_channels_json}" ${i})
  if(key MATCHES "^_") # _doc and other comments
    continue()
  endif()
  string(JSON channel TYPE "${tank_channels_json}" ${key})
  if(NOT key MATCHES "^[A-Z][A-Z0-9_]*$" OR NOT channel STREQUAL "STRING")
    message(FATAL_ERROR "${TANK_CHANNELS_JSON}: key '${key}': keys are UPPER_CASE names, values strings")
  endif()
  string(JSON channel GET "${tank_channels_json}" ${key})
  if(NOT channel MATCHES "^[A-Za-z0-9_]+$")
    message(FATAL_ERROR "${TANK_CHANNELS_JSON}: ${key}: channel '${channel}' may hold only A-Z, a-z, 0-9, _")
  endif()
  string(APPEND tank_channels_h "#define TANK_CHANNEL_${key} \"${channel}\"\n")
endforeach()
string(APPEND tank_channels_h "\n#endif\n")
# Rewritten only when the text changes, so that a re-configure does not rebuild everything.
set(TANK_CHANNELS_DIR ${CMAKE_BINARY_DIR}/protocol/channels)
file(CONFIGURE OUTPUT ${TANK_CHANNELS_DIR}/tank_channels.h CONTENT "${tank_channels_h}" @ONLY)

# Targets in other folders (the fuzz targets) that compile protocol sources wait for the generated headers.
add_custom_target(tank_rig_generated DEPENDS ${TANK_RIG_GEN_DIR}/tank_rig.h ${TANK_RIG_GEN_DIR}/tank_rig_allowed.h
                                                   ${TANK_RIG_GEN_DIR}/tank_rig_layout.h)

add_library(tank_protocol STATIC e2e.c rig.c bus_budget.c signal_codec.c vendor_map.c cia401_scaling.c rig_rx.c
                              can_bus.c rig_telemetry.c rig_text.c candump_log.c bus_inject.c
                              ${TANK_RIG_GEN_DIR}/tank_rig_allowed.h ${TANK_RIG_GEN_DIR}/tank_rig_layout.h)
target_include_directories(tank_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${TANK_CHANNELS_DIR})
target_link_libraries(tank_protocol PUBLIC tank_common tank_rig_gen tank_lcmtypes)
tank_strict(tank_protocol)

add_executable(tank-bus tank_bus_main.c)
target_link_libraries(tank-bus PRIVATE tank_protocol)
tank_strict(tank-bus)


# libFuzzer needs clang; scripts/fuzz configures a clang build directory of its own.
if(CMAKE_C_COMPILER_ID MATCHES "Clang")
  add_subdirectory(fuzz)
endif()
