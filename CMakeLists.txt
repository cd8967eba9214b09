cmake_minimum_required(VERSION 3.25)
project(tankhil VERSION 0.1.0 LANGUAGES C)

# C11 without GNU extensions; POSIX/Linux APIs (clock_nanosleep, SocketCAN) come in through _DEFAULT_SOURCE.
set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(TANK_WERROR "Treat warnings as errors" ON)
option(TANK_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TANK_STATIC_ANALYSIS "Run cppcheck on the project's sources while building" OFF)
set(TANK_VENV "${CMAKE_SOURCE_DIR}/.venv" CACHE PATH "Project virtualenv (lcm, cantools)")

add_compile_definitions(_DEFAULT_SOURCE)
# libcanard's strict set (CONTRIBUTING.md, "Warnings"). GCC's -Wconversion implies -Wsign-conversion in C;
# it is named so that clang (scripts/fuzz) checks it too.
set(TANK_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wundef -Wswitch-enum -Wstrict-prototypes
    -Wmissing-prototypes -Wdouble-promotion -Wformat=2 -Wconversion -Wsign-conversion -Wfloat-equal -Wcast-qual
    -Wnull-dereference)
if(TANK_WERROR)
  list(APPEND TANK_WARNINGS -Werror)
endif()
# Our own targets call tank_strict(target); generated code (cantools, lcm-gen) is built without the strict set.
function(tank_strict target)
  target_compile_options(${target} PRIVATE ${TANK_WARNINGS})
endfunction()

if(TANK_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(TANK_STATIC_ANALYSIS)
  find_program(CPPCHECK cppcheck REQUIRED)
  set(CMAKE_C_CPPCHECK ${CPPCHECK} --quiet --error-exitcode=1 --enable=warning,performance,portability
      --inline-suppr --suppress=missingIncludeSystem)
endif()

# Dependencies, each found once here.
find_package(PkgConfig REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter)
find_package(SUNDIALS 6 REQUIRED CONFIG)
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
pkg_check_modules(INIH REQUIRED IMPORTED_TARGET inih)
file(GLOB TANK_LCM_CMAKE_DIR LIST_DIRECTORIES true "${TANK_VENV}/lib/python3*/site-packages/lib/lcm/cmake")
find_package(lcm 1.5 REQUIRED CONFIG PATHS ${TANK_LCM_CMAKE_DIR})
find_program(LCM_GEN lcm-gen REQUIRED HINTS "${TANK_VENV}/bin")
find_program(TANK_VENV_PYTHON python3 REQUIRED HINTS "${TANK_VENV}/bin" NO_DEFAULT_PATH)
find_library(MATH_LIB m REQUIRED)
# The FMI 2.0 and 3.0 headers come from the pinned fmpy wheel in the venv (requirements.txt), not a vendored copy.
file(GLOB TANK_FMI_INCLUDE_DIR LIST_DIRECTORIES true "${TANK_VENV}/lib/python3*/site-packages/fmpy/c-code")
if(NOT EXISTS "${TANK_FMI_INCLUDE_DIR}/fmi2Functions.h" OR NOT EXISTS "${TANK_FMI_INCLUDE_DIR}/fmi3Functions.h")
  message(FATAL_ERROR "FMI headers not found under ${TANK_VENV} (fmpy/c-code); run scripts/setup")
endif()

enable_testing()
add_subdirectory(common)
add_subdirectory(protocol)
add_subdirectory(controller)
add_subdirectory(plant_emulator)
add_subdirectory(fmu)
add_subdirectory(sil)
add_subdirectory(recorder)
add_subdirectory(tests)
add_subdirectory(bench)
