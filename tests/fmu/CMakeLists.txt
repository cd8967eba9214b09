# The second plant of the FMU import tests: three_tanks.c packed as an FMI 3.0 co-simulation FMU,
# build/tests/fmu/three_tanks.fmu (tests/python/fmu, docs/fmi.md).
set(stage ${CMAKE_CURRENT_BINARY_DIR}/stage)
add_library(three_tanks SHARED three_tanks.c)
set_target_properties(three_tanks PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${stage}/binaries/x86_64-linux)
target_include_directories(three_tanks SYSTEM PRIVATE ${TANK_FMI_INCLUDE_DIR})
target_link_libraries(three_tanks PRIVATE ${MATH_LIB})
tank_strict(three_tanks)
set(fmu ${CMAKE_CURRENT_BINARY_DIR}/three_tanks.fmu)
add_custom_command(
  OUTPUT ${fmu}
  COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription.xml ${stage}/
  COMMAND ${CMAKE_COMMAND} -E rm -f ${fmu}
  COMMAND ${CMAKE_COMMAND} -E chdir ${stage} ${CMAKE_COMMAND} -E tar cf ${fmu} --format=zip modelDescription.xml
          binaries
  DEPENDS three_tanks ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription.xml
  COMMENT "Packing the test plant three_tanks.fmu (FMI 3.0)"
  VERBATIM)
add_custom_target(three_tanks_fmu ALL DEPENDS ${fmu})
