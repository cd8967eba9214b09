# Fails when the committed docs/config-plant.md differs from what `tank-plant --help-config` prints.
execute_process(COMMAND ${PLANT_BIN} --help-config OUTPUT_VARIABLE generated RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "tank-plant --help-config failed with status ${rc}")
endif()
file(READ ${PLANT_DOC} committed)
if(NOT generated STREQUAL committed)
  message(FATAL_ERROR "${PLANT_DOC} is stale: regenerate it with\n  build/bin/tank-plant --help-config > docs/config-plant.md")
endif()
