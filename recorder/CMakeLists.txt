# tank-record: the run recorder of `hil run` (bus log and LCM event log in one batched process).
add_library(tank_recorder STATIC tank_record.c)
target_include_directories(tank_recorder PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tank_recorder PUBLIC tank_common)
tank_strict(tank_recorder)

add_executable(tank-record main.c)
target_link_libraries(tank-record PRIVATE tank_recorder)
tank_strict(tank-record)
