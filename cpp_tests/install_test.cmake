# ctest script: installs the built tree into a fresh prefix and uses it from outside, the way
# a packager and a downstream project would:
# 1. `cmake --install BUILD_DIR --prefix WORK_DIR/prefix`; the layout is complete, the shared
#    library carries its SONAME and the symlink chain libgisd.so -> SONAME -> real file holds;
# 2. consumer/ (a separate CMake project) finds it with find_package(gisd VERSION EXACT),
#    whose version file also refuses an ABI-incompatible version; its C, C++ (gisd.hpp) and
#    statically linked programs run, and so does examples/analyse_ply.c on each PLY file;
# 3. the prefix is moved elsewhere (both package files are relocatable) and consumer/consumer.c
#    is built with `pkg-config --cflags --libs gisd`, then again against the static library
#    with `pkg-config --static --libs gisd`, and run.
#
#   cmake -D BUILD_DIR=... -D SOURCE_DIR=... -D WORK_DIR=... -D VERSION=0.1.0
#         -D SONAME=libgisd.so.0.1 -D INCOMPATIBLE_VERSION=0.2 -D C_COMPILER=cc
#         -D CXX_COMPILER=c++ -D PKG_CONFIG=pkg-config -D READELF=readelf
#         -D "PLY_FILES=a.ply;b.ply" -P install_test.cmake

cmake_minimum_required(VERSION 3.18)

foreach(_var IN ITEMS BUILD_DIR SOURCE_DIR WORK_DIR VERSION SONAME INCOMPATIBLE_VERSION
                      C_COMPILER CXX_COMPILER PKG_CONFIG READELF PLY_FILES)
  if(NOT DEFINED ${_var})
    message(FATAL_ERROR "install_test.cmake: -D ${_var}=... is required")
  endif()
endforeach()

# Runs a command; fails the test with its output unless it exits 0. OUTPUT_VARIABLE receives
# stdout.
function(run)
  cmake_parse_arguments(PARSE_ARGV 0 arg "" "OUTPUT_VARIABLE" "COMMAND")
  execute_process(COMMAND ${arg_COMMAND} RESULT_VARIABLE result OUTPUT_VARIABLE out
    ERROR_VARIABLE err)
  if(NOT result EQUAL 0)
    string(REPLACE ";" " " text "${arg_COMMAND}")
    message(FATAL_ERROR "`${text}` failed (${result}):\n${out}\n${err}")
  endif()
  if(arg_OUTPUT_VARIABLE)
    set(${arg_OUTPUT_VARIABLE} "${out}" PARENT_SCOPE)
  endif()
endfunction()

# Runs a consumer program; it must exit 0 and print "consumer: ok".
function(run_consumer)
  run(COMMAND ${ARGN} OUTPUT_VARIABLE out)
  if(NOT out MATCHES "consumer: ok")
    message(FATAL_ERROR "${ARGN} printed:\n${out}")
  endif()
  message(STATUS "${out}")
endfunction()

# The DT_NEEDED entries of an ELF file.
function(needed_libraries file out_var)
  run(COMMAND "${READELF}" -d "${file}" OUTPUT_VARIABLE dynamic)
  string(REGEX MATCHALL "Shared library: \\[[^]]+\\]" needed "${dynamic}")
  set(${out_var} "${needed}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

# 1. Install and check the layout.
run(COMMAND "${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${prefix}")
foreach(_file IN ITEMS include/gisd.h include/gisd.hpp lib/libgisd.a lib/libgisd.so.${VERSION}
                       lib/cmake/gisd/gisdConfig.cmake lib/cmake/gisd/gisdConfigVersion.cmake
                       lib/pkgconfig/gisd.pc)
  if(NOT EXISTS "${prefix}/${_file}")
    message(FATAL_ERROR "not installed: ${_file}")
  endif()
endforeach()
file(READ_SYMLINK "${prefix}/lib/libgisd.so" _link)
file(READ_SYMLINK "${prefix}/lib/${SONAME}" _soname_link)
if(NOT _link STREQUAL SONAME OR NOT _soname_link STREQUAL "libgisd.so.${VERSION}")
  message(FATAL_ERROR "symlinks: libgisd.so -> ${_link}, ${SONAME} -> ${_soname_link}")
endif()
run(COMMAND "${READELF}" -d "${prefix}/lib/libgisd.so.${VERSION}" OUTPUT_VARIABLE _dynamic)
if(NOT _dynamic MATCHES "Library soname: \\[${SONAME}\\]")
  message(FATAL_ERROR "libgisd.so.${VERSION} lacks the SONAME ${SONAME}:\n${_dynamic}")
endif()

# 2. A CMake project using find_package(gisd).
set(build "${WORK_DIR}/consumer")
run(COMMAND "${CMAKE_COMMAND}" -S "${SOURCE_DIR}/cpp_tests/consumer" -B "${build}"
  -D "CMAKE_PREFIX_PATH=${prefix}" -D CMAKE_BUILD_TYPE=Release
  -D "CMAKE_C_COMPILER=${C_COMPILER}" -D "CMAKE_CXX_COMPILER=${CXX_COMPILER}"
  -D "GISD_EXPECTED_VERSION=${VERSION}" -D "GISD_INCOMPATIBLE_VERSION=${INCOMPATIBLE_VERSION}"
  -D "GISD_EXAMPLES_DIR=${SOURCE_DIR}/examples")
run(COMMAND "${CMAKE_COMMAND}" --build "${build}")
needed_libraries("${build}/consumer_c" _needed)
if(NOT _needed MATCHES "\\[${SONAME}\\]")
  message(FATAL_ERROR "consumer_c does not record ${SONAME}: ${_needed}")
endif()
needed_libraries("${build}/consumer_static" _needed)
if(_needed MATCHES "libgisd")
  message(FATAL_ERROR "consumer_static links libgisd dynamically: ${_needed}")
endif()
run_consumer("${build}/consumer_c")
run_consumer("${build}/consumer_cpp")
run_consumer("${build}/consumer_static")
foreach(_ply IN LISTS PLY_FILES)
  run(COMMAND "${build}/analyse_ply" "${_ply}" OUTPUT_VARIABLE _out)
  if(NOT _out MATCHES "feature graph: [0-9]+ vertices" OR NOT _out MATCHES "symmetries: [0-9]+")
    message(FATAL_ERROR "analyse_ply ${_ply} printed:\n${_out}")
  endif()
  message(STATUS "${_out}")
endforeach()

# 3. pkg-config, from a moved prefix.
set(moved "${WORK_DIR}/moved")
file(RENAME "${prefix}" "${moved}")
set(ENV{PKG_CONFIG_PATH} "${moved}/lib/pkgconfig")
run(COMMAND "${PKG_CONFIG}" --modversion gisd OUTPUT_VARIABLE _version)
string(STRIP "${_version}" _version)
if(NOT _version STREQUAL VERSION)
  message(FATAL_ERROR "pkg-config --modversion gisd: ${_version}, expected ${VERSION}")
endif()
run(COMMAND "${PKG_CONFIG}" --cflags --libs gisd OUTPUT_VARIABLE _flags)
separate_arguments(_flags UNIX_COMMAND "${_flags}")
string(FIND "${_flags}" "-I${moved}/" _at)
if(_at EQUAL -1)
  message(FATAL_ERROR "pkg-config --cflags gisd does not follow the moved prefix: ${_flags}")
endif()
set(_source "${SOURCE_DIR}/cpp_tests/consumer/consumer.c")
set(_strict -std=c99 -Wall -Wextra -Werror -pedantic)
run(COMMAND "${C_COMPILER}" ${_strict} "${_source}" ${_flags} -lm -o "${WORK_DIR}/pc_consumer")
set(ENV{LD_LIBRARY_PATH} "${moved}/lib")
run_consumer("${WORK_DIR}/pc_consumer")
unset(ENV{LD_LIBRARY_PATH})
run(COMMAND "${PKG_CONFIG}" --static --cflags --libs gisd OUTPUT_VARIABLE _flags)
separate_arguments(_flags UNIX_COMMAND "${_flags}")
# -lgisd would pick the shared library; -l:libgisd.a names the archive (GNU ld).
list(TRANSFORM _flags REPLACE "^-lgisd$" "-l:libgisd.a")
run(COMMAND "${C_COMPILER}" ${_strict} "${_source}" ${_flags} -lm -o "${WORK_DIR}/pc_static")
run_consumer("${WORK_DIR}/pc_static")

file(REMOVE_RECURSE "${WORK_DIR}")
