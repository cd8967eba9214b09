# Software in the loop: the controller node and the plant runner in one process on an in-memory bus.
add_library(tank_sil STATIC sil_bus.c)
target_include_directories(tank_sil PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tank_sil PUBLIC tank_common)
tank_strict(tank_sil)

# A relative fuzzy.fis that is not found from the working directory is looked up in the source tree.
get_filename_component(TANK_REPO_DIR ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)
add_executable(tank-sil main.c)
target_compile_definitions(tank-sil PRIVATE TANK_SOURCE_DIR="${TANK_REPO_DIR}")
target_link_libraries(tank-sil PRIVATE tank_sil tank_controller tank_plant tank_protocol tank_lcmtypes)
tank_strict(tank-sil)
