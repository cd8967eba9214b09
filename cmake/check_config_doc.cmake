# Fails when a committed key reference (docs/config-*.md) differs from what the program's --help-config
# prints, so the generated docs cannot go stale. Used by the controller's and the plant's unit tests:
#   cmake -DEXE=path/to/tank-plant -DDOC=docs/config-plant.md -DOUT=generated.md -P check_config_doc.cmake
foreach(var EXE DOC OUT)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "check_config_doc.cmake: -D${var}=... is required (EXE, DOC and OUT)")
  endif()
endforeach()
execute_process(COMMAND ${EXE} --help-config OUTPUT_FILE ${OUT} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${EXE} --help-config failed with status ${rc}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${OUT} ${DOC} RESULT_VARIABLE differ)
if(NOT differ EQUAL 0)
  message(FATAL_ERROR "${DOC} is stale: regenerate it with\n  ${EXE} --help-config > ${DOC}")
endif()
