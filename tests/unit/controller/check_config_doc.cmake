# Usage: cmake -DEXE=tank-controller -DDOC=docs/config-controller.md -DOUT=tmp.md -P check_config_doc.cmake
execute_process(COMMAND ${EXE} --help-config OUTPUT_FILE ${OUT} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${EXE} --help-config failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${OUT} ${DOC} RESULT_VARIABLE differ)
if(NOT differ EQUAL 0)
  message(FATAL_ERROR "${DOC} is stale: regenerate it with '${EXE} --help-config > ${DOC}'")
endif()
