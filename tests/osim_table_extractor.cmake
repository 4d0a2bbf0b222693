# Runs scripts/extract_osim_attachments.py on MODEL and requires its output to be TABLE
# byte for byte (tests/CMakeLists.txt, osim_table_extractor_*).
execute_process(COMMAND ${PYTHON} ${SCRIPT} ${MODEL} OUTPUT_FILE ${OUT} RESULT_VARIABLE status)
if(NOT status EQUAL 0)
  message(FATAL_ERROR "the extractor failed on ${MODEL}: ${status}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${OUT} ${TABLE} RESULT_VARIABLE differ)
if(NOT differ EQUAL 0)
  message(FATAL_ERROR "${TABLE} is not what scripts/extract_osim_attachments.py writes from ${MODEL} (see ${OUT})")
endif()
message(STATUS "${TABLE}: byte-identical to the extractor's output")
