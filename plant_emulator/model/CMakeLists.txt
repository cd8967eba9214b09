# tank_plant_model: the coupled-tank ODE (nonlinear and the paper's linear model) on SUNDIALS CVODE.
add_library(tank_plant_model STATIC tank_model.c tank_nonlinear.c tank_linear.c tank_linearize.c tank_nvector.c)
target_include_directories(tank_plant_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tank_plant_model
  PUBLIC SUNDIALS::cvode SUNDIALS::nvecserial SUNDIALS::sunmatrixdense SUNDIALS::sunlinsoldense
         SUNDIALS::sunnonlinsolfixedpoint tank_common ${MATH_LIB})
tank_strict(tank_plant_model)
