# firmware_loop: a generated robot + the IFPC runtime in a plain C program (see main.c).
#
#   cmake -S examples/firmware_loop -B build/fwloop -DIFPC_FOLDER=generated/talos_rf
#   cmake --build build/fwloop
#   build/fwloop/firmware_loop talos.trace talos_c.csv
#
# Both feet's controllers in one program (a walk: the trace says which instance ticks, see main.c):
#
#   cmake -S examples/firmware_loop -B build/fwloop-walk -DIFPC_FOLDER=generated/talos_rf \
#         -DIFPC_FOLDER2=generated/talos_rf_second
#
# What a firmware project takes from a generated folder: include/<prefix>.h and
# src/<prefix>_terms.c (the one model function the runtime calls), plus runtime/c/ifpc.c,
# ifpc_linalg.c and their headers, compiled with IFPC_PREFIX=<prefix> and IFPC_PREFIX_UC=<PREFIX>
# (and IFPC_REAL=float for a folder derived with `ifpc derive --real float`, from its MANIFEST.json).
# With two folders the runtime is compiled twice, once per prefix (runtime/c/ifpc.h, "Names and
# instances": every external symbol carries the prefix, so the two instances link with no clash).
cmake_minimum_required(VERSION 3.13)
project(ifpc_firmware_loop C)

get_filename_component(IFPC_REPO "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
set(IFPC_FOLDER "${IFPC_REPO}/generated/hrp2_sagittal" CACHE PATH "generated folder (ifpc derive output)")
set(IFPC_FOLDER2 "" CACHE PATH "optional second generated folder (same joints, same real type): a second instance")
set(IFPC_RUNTIME "${IFPC_REPO}/runtime/c" CACHE PATH "IFPC runtime sources")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "build type" FORCE)
endif()
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_C_FLAGS_RELEASE "-O2")
set(IFPC_WARNINGS -Wall -Wextra -Werror -pedantic -Werror=vla)

# The generated model. The runtime calls only <prefix>_terms, so by default only its source is
# compiled; IFPC_WHOLE_FOLDER=ON uses the folder's own CMakeLists.txt (every term function).
option(IFPC_WHOLE_FOLDER "build every src/*.c of the generated folder (its CMakeLists.txt)" OFF)
find_library(IFPC_LIBM m)

# One runtime instance for a generated folder: the model library <prefix> and the runtime compiled for it,
# ifpc_runtime_<prefix>; sets <out>_PREFIX, <out>_PREFIX_UC and <out>_REAL in the caller.
function(ifpc_instance folder out)
  get_filename_component(folder "${folder}" ABSOLUTE BASE_DIR "${IFPC_REPO}")
  # The prefix is the name of the folder's one header, include/<prefix>.h.
  file(GLOB _headers "${folder}/include/*.h")
  list(LENGTH _headers _n)
  if(NOT _n EQUAL 1)
    message(FATAL_ERROR "${folder}/include: expected one <prefix>.h, found ${_n}")
  endif()
  get_filename_component(_prefix "${_headers}" NAME_WE)
  string(TOUPPER "${_prefix}" _prefix_uc)
  # The folder's real type (MANIFEST.json "real"): the runtime is compiled in the same one.
  file(READ "${folder}/MANIFEST.json" _manifest)
  if(_manifest MATCHES "\"real\": *\"([a-z]+)\"")
    set(_real "${CMAKE_MATCH_1}")
  else()
    set(_real double)
  endif()
  if(NOT _real STREQUAL "double" AND NOT _real STREQUAL "float")
    message(FATAL_ERROR "${folder}/MANIFEST.json: unknown real type ${_real}")
  endif()
  message(STATUS "IFPC folder ${folder}: ${_prefix}, ${_real}")

  if(IFPC_WHOLE_FOLDER)
    add_subdirectory("${folder}" "${CMAKE_CURRENT_BINARY_DIR}/${_prefix}")
  else()
    add_library(${_prefix} STATIC "${folder}/src/${_prefix}_terms.c")
    target_include_directories(${_prefix} PUBLIC "${folder}/include")
    if(IFPC_LIBM)
      target_link_libraries(${_prefix} PUBLIC ${IFPC_LIBM})
    endif()
  endif()

  # The runtime, compiled for this robot (its own copy of ifpc.c and ifpc_linalg.c: <prefix>_ifpc_* symbols).
  add_library(ifpc_runtime_${_prefix} STATIC "${IFPC_RUNTIME}/ifpc.c" "${IFPC_RUNTIME}/ifpc_linalg.c")
  target_include_directories(ifpc_runtime_${_prefix} PUBLIC "${IFPC_RUNTIME}")
  target_compile_definitions(ifpc_runtime_${_prefix} PRIVATE IFPC_PREFIX=${_prefix} IFPC_PREFIX_UC=${_prefix_uc}
                             IFPC_REAL=${_real})
  target_compile_options(ifpc_runtime_${_prefix} PRIVATE ${IFPC_WARNINGS})
  target_link_libraries(ifpc_runtime_${_prefix} PUBLIC ${_prefix})
  set(${out}_PREFIX "${_prefix}" PARENT_SCOPE)
  set(${out}_PREFIX_UC "${_prefix_uc}" PARENT_SCOPE)
  set(${out}_REAL "${_real}" PARENT_SCOPE)
endfunction()

ifpc_instance("${IFPC_FOLDER}" FIRST)
add_executable(firmware_loop main.c)
target_compile_options(firmware_loop PRIVATE ${IFPC_WARNINGS})
target_compile_definitions(firmware_loop PRIVATE IFPC_PREFIX=${FIRST_PREFIX} IFPC_PREFIX_UC=${FIRST_PREFIX_UC}
                           IFPC_REAL=${FIRST_REAL})
target_link_libraries(firmware_loop PRIVATE ifpc_runtime_${FIRST_PREFIX})
if(IFPC_FOLDER2)
  ifpc_instance("${IFPC_FOLDER2}" SECOND)
  if(SECOND_PREFIX STREQUAL FIRST_PREFIX)
    message(FATAL_ERROR "IFPC_FOLDER and IFPC_FOLDER2 have the same prefix ${FIRST_PREFIX}: two instances need two")
  endif()
  if(NOT SECOND_REAL STREQUAL FIRST_REAL)
    message(FATAL_ERROR "IFPC_FOLDER is ${FIRST_REAL}, IFPC_FOLDER2 ${SECOND_REAL}: the instances of one program share ifpc_real")
  endif()
  # main.c declares the second instance itself (IFPC_DECLARE_INSTANCE) from these
  target_compile_definitions(firmware_loop PRIVATE FWL_PREFIX2=${SECOND_PREFIX} FWL_PREFIX2_UC=${SECOND_PREFIX_UC})
  target_link_libraries(firmware_loop PRIVATE ifpc_runtime_${SECOND_PREFIX})
endif()
