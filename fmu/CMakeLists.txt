# fmu/: the nonlinear coupled-tank model (plant_emulator/model, the emulator's own code) as FMI 2.0 and
# FMI 3.0 co-simulation FMUs, build/fmu/coupled_tanks.fmu and build/fmu/coupled_tanks_fmi3.fmu (docs/fmi.md).
#   tank_fmu            static library: variable table, instance state machine, both FMI APIs (unit tests)
#   tank-fmu-describe   writes modelDescription.xml / buildDescription.xml from the table at build time
#   coupled_tanks_fmi2/3  the FMUs' shared objects: position-independent copies of the model and the core,
#                       SUNDIALS linked statically, only fmi2*/fmi3* exported (fmu_exports.map)
# The FMI headers are fmpy's (TANK_FMI_INCLUDE_DIR, the pinned wheel), not a vendored copy.

get_target_property(tank_fmu_model_dir tank_plant_model SOURCE_DIR)
get_target_property(tank_fmu_model_sources tank_plant_model SOURCES)
list(TRANSFORM tank_fmu_model_sources PREPEND "${tank_fmu_model_dir}/")
file(GLOB tank_fmu_model_headers "${tank_fmu_model_dir}/*.h")
set(tank_fmu_common_sources ${PROJECT_SOURCE_DIR}/common/tank_error.c)
set(tank_fmu_common_headers ${PROJECT_SOURCE_DIR}/common/tank_error.h)
set(tank_fmu_core_sources ${CMAKE_CURRENT_SOURCE_DIR}/fmu_vars.c ${CMAKE_CURRENT_SOURCE_DIR}/fmu_slave.c)
set(tank_fmu_core_headers ${CMAKE_CURRENT_SOURCE_DIR}/fmu_vars.h ${CMAKE_CURRENT_SOURCE_DIR}/fmu_slave.h)

add_library(tank_fmu STATIC fmu_vars.c fmu_slave.c fmi2_functions.c fmi3_functions.c)
target_include_directories(tank_fmu PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(tank_fmu SYSTEM PUBLIC ${TANK_FMI_INCLUDE_DIR})
target_link_libraries(tank_fmu PUBLIC tank_plant_model tank_common)
tank_strict(tank_fmu)

add_executable(tank-fmu-describe fmu_describe.c fmu_vars.c)
target_include_directories(tank-fmu-describe PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(tank-fmu-describe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
tank_strict(tank-fmu-describe)

# One position-independent copy of the model and the core for both shared objects.
add_library(tank_fmu_pic OBJECT ${tank_fmu_core_sources} ${tank_fmu_model_sources} ${tank_fmu_common_sources})
set_target_properties(tank_fmu_pic PROPERTIES POSITION_INDEPENDENT_CODE ON C_VISIBILITY_PRESET hidden)
target_include_directories(tank_fmu_pic PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${tank_fmu_model_dir}
                                                ${PROJECT_SOURCE_DIR}/common)
target_link_libraries(tank_fmu_pic PRIVATE SUNDIALS::cvode_static)
tank_strict(tank_fmu_pic)

# tank_fmu_package(VERSION 2|3 PLATFORM DIR FMU FILE API SOURCE): shared object, XML, sources, zip.
function(tank_fmu_package version platform fmu_name api_source)
  set(stage ${CMAKE_CURRENT_BINARY_DIR}/stage${version})
  set(target coupled_tanks_fmi${version})
  add_library(${target} SHARED ${api_source} $<TARGET_OBJECTS:tank_fmu_pic>)
  set_target_properties(${target} PROPERTIES OUTPUT_NAME coupled_tanks PREFIX "" C_VISIBILITY_PRESET hidden
                        LIBRARY_OUTPUT_DIRECTORY ${stage}/binaries/${platform}
                        LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fmu_exports.map)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${tank_fmu_model_dir}
                                               ${PROJECT_SOURCE_DIR}/common)
  target_include_directories(${target} SYSTEM PRIVATE ${TANK_FMI_INCLUDE_DIR})
  # Static SUNDIALS (Debian builds its .a position independent): the FMU needs only libc and libm.
  target_link_libraries(${target} PRIVATE SUNDIALS::cvode_static SUNDIALS::nvecserial_static
                        SUNDIALS::sunmatrixdense_static SUNDIALS::sunlinsoldense_static
                        SUNDIALS::sunnonlinsolfixedpoint_static ${MATH_LIB})
  target_link_options(${target} PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/fmu_exports.map"
                      -Wl,--no-undefined)
  tank_strict(${target})

  set(sources ${api_source} ${tank_fmu_core_sources} ${tank_fmu_model_sources} ${tank_fmu_common_sources})
  set(headers ${tank_fmu_core_headers} ${tank_fmu_model_headers} ${tank_fmu_common_headers})
  set(source_names)
  foreach(f IN LISTS sources)
    get_filename_component(n ${f} NAME)
    list(APPEND source_names ${n})
  endforeach()
  set(xml_commands COMMAND tank-fmu-describe ${version} ${stage}/modelDescription.xml)
  set(xml_outputs ${stage}/modelDescription.xml)
  if(version STREQUAL "2")
    list(APPEND xml_commands ${source_names})
  else()
    list(APPEND xml_commands COMMAND tank-fmu-describe build ${stage}/sources/buildDescription.xml
         ${source_names})
    list(APPEND xml_outputs ${stage}/sources/buildDescription.xml)
  endif()
  set(fmu ${CMAKE_CURRENT_BINARY_DIR}/${fmu_name})
  add_custom_command(
    OUTPUT ${fmu}
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${stage}/sources
    COMMAND ${CMAKE_COMMAND} -E make_directory ${stage}/sources
    COMMAND ${CMAKE_COMMAND} -E copy ${sources} ${headers} ${stage}/sources/
    ${xml_commands}
    COMMAND ${CMAKE_COMMAND} -E rm -f ${fmu}
    COMMAND ${CMAKE_COMMAND} -E chdir ${stage} ${CMAKE_COMMAND} -E tar cf ${fmu} --format=zip
            modelDescription.xml binaries sources
    DEPENDS ${target} tank-fmu-describe ${sources} ${headers}
    COMMENT "Packing ${fmu_name} (FMI ${version}.0 co-simulation)"
    VERBATIM)
  add_custom_target(${target}_fmu ALL DEPENDS ${fmu})
endfunction()

tank_fmu_package(2 linux64 coupled_tanks.fmu ${CMAKE_CURRENT_SOURCE_DIR}/fmi2_functions.c)
tank_fmu_package(3 x86_64-linux coupled_tanks_fmi3.fmu ${CMAKE_CURRENT_SOURCE_DIR}/fmi3_functions.c)

# The importer (model.kind = fmu): unzip (zlib), modelDescription.xml, dlopen, FMI 2.0/3.0 co-simulation.
find_package(ZLIB REQUIRED)
add_library(tank_fmu_host STATIC fmu_zip.c fmu_md.c fmu_host.c)
target_include_directories(tank_fmu_host PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(tank_fmu_host SYSTEM PRIVATE ${TANK_FMI_INCLUDE_DIR})
target_link_libraries(tank_fmu_host PUBLIC tank_common PRIVATE ZLIB::ZLIB ${CMAKE_DL_LIBS} ${MATH_LIB})
tank_strict(tank_fmu_host)
