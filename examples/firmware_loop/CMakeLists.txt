# firmware_loop: a generated robot + the IFPC runtime in a plain C program (see main.c).
#
#   cmake -S examples/firmware_loop -B build/fwloop -DIFPC_FOLDER=generated/talos_rf
#   cmake --build build/fwloop
#   build/fwloop/firmware_loop talos.trace talos_c.csv
#
# What a firmware project takes from a generated folder: include/<prefix>.h and
# src/<prefix>_terms.c (the one model function the runtime calls), plus runtime/c/ifpc.c,
# ifpc_linalg.c and their headers, compiled with IFPC_PREFIX=<prefix> and IFPC_PREFIX_UC=<PREFIX>
# (and IFPC_REAL=float for a folder derived with `ifpc derive --real float`, from its MANIFEST.json).
cmake_minimum_required(VERSION 3.13)
project(ifpc_firmware_loop C)

get_filename_component(IFPC_REPO "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
set(IFPC_FOLDER "${IFPC_REPO}/generated/hrp2_sagittal" CACHE PATH "generated folder (ifpc derive output)")
set(IFPC_RUNTIME "${IFPC_REPO}/runtime/c" CACHE PATH "IFPC runtime sources")
get_filename_component(IFPC_FOLDER "${IFPC_FOLDER}" ABSOLUTE BASE_DIR "${IFPC_REPO}")

# The prefix is the name of the folder's one header, include/<prefix>.h.
file(GLOB _ifpc_headers "${IFPC_FOLDER}/include/*.h")
list(LENGTH _ifpc_headers _n)
if(NOT _n EQUAL 1)
  message(FATAL_ERROR "${IFPC_FOLDER}/include: expected one <prefix>.h, found ${_n}")
endif()
get_filename_component(IFPC_PREFIX "${_ifpc_headers}" NAME_WE)
string(TOUPPER "${IFPC_PREFIX}" IFPC_PREFIX_UC)

# The folder's real type (MANIFEST.json "real"): the runtime is compiled in the same one.
file(READ "${IFPC_FOLDER}/MANIFEST.json" _ifpc_manifest)
if(_ifpc_manifest MATCHES "\"real\": *\"([a-z]+)\"")
  set(IFPC_REAL "${CMAKE_MATCH_1}")
else()
  set(IFPC_REAL double)
endif()
if(NOT IFPC_REAL STREQUAL "double" AND NOT IFPC_REAL STREQUAL "float")
  message(FATAL_ERROR "${IFPC_FOLDER}/MANIFEST.json: unknown real type ${IFPC_REAL}")
endif()
message(STATUS "IFPC folder ${IFPC_FOLDER}: ${IFPC_PREFIX}, ${IFPC_REAL}")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "build type" FORCE)
endif()
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_C_FLAGS_RELEASE "-O2")

# The generated model. The runtime calls only <prefix>_terms, so by default only its source is
# compiled; IFPC_WHOLE_FOLDER=ON uses the folder's own CMakeLists.txt (every term function).
option(IFPC_WHOLE_FOLDER "build every src/*.c of the generated folder (its CMakeLists.txt)" OFF)
if(IFPC_WHOLE_FOLDER)
  add_subdirectory("${IFPC_FOLDER}" "${CMAKE_CURRENT_BINARY_DIR}/${IFPC_PREFIX}")
else()
  add_library(${IFPC_PREFIX} STATIC "${IFPC_FOLDER}/src/${IFPC_PREFIX}_terms.c")
  target_include_directories(${IFPC_PREFIX} PUBLIC "${IFPC_FOLDER}/include")
  find_library(IFPC_LIBM m)
  if(IFPC_LIBM)
    target_link_libraries(${IFPC_PREFIX} PUBLIC ${IFPC_LIBM})
  endif()
endif()

# The runtime, compiled for this robot.
add_library(ifpc_runtime STATIC "${IFPC_RUNTIME}/ifpc.c" "${IFPC_RUNTIME}/ifpc_linalg.c")
target_include_directories(ifpc_runtime PUBLIC "${IFPC_RUNTIME}")
target_compile_definitions(ifpc_runtime PUBLIC IFPC_PREFIX=${IFPC_PREFIX} IFPC_PREFIX_UC=${IFPC_PREFIX_UC} IFPC_REAL=${IFPC_REAL})
target_link_libraries(ifpc_runtime PUBLIC ${IFPC_PREFIX})

set(IFPC_WARNINGS -Wall -Wextra -Werror -pedantic -Werror=vla)
target_compile_options(ifpc_runtime PRIVATE ${IFPC_WARNINGS})

add_executable(firmware_loop main.c)
target_compile_options(firmware_loop PRIVATE ${IFPC_WARNINGS})
target_link_libraries(firmware_loop PRIVATE ifpc_runtime)
