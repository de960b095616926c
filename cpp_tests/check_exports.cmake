# ctest script: every function declared in the C header is a defined dynamic symbol of the
# shared library, and so is every entry point the foundation issue requires.
#
#   cmake -D HEADER=include/gisd.h -D LIBRARY=target/release/libgisd.so -D NM=nm -P check_exports.cmake

cmake_minimum_required(VERSION 3.18)

foreach(_var IN ITEMS HEADER LIBRARY NM)
  if(NOT DEFINED ${_var})
    message(FATAL_ERROR "check_exports.cmake: -D ${_var}=... is required")
  endif()
endforeach()

# Entry points required by name (issue 2); the header must declare them too.
set(required
  gisd_version gisd_last_error_message
  gisd_surface_from_points gisd_surface_from_mesh gisd_surface_free gisd_surface_vertex_count
  gisd_params_default
  gisd_analysis_new gisd_analysis_run gisd_analysis_free gisd_analysis_sample_count)

file(READ "${HEADER}" header)
# Drop comments (they mention function names in prose), then take every `name(` that
# begins a declaration; `(*gisd_progress_fn)(` is a typedef, not a function.
string(REGEX REPLACE "/\\*([^*]|\\*+[^*/])*\\*+/" "" header "${header}")
string(REGEX REPLACE "//[^\n]*" "" header "${header}")
string(REGEX MATCHALL "[ *]gisd_[a-z0-9_]+[ \t]*\\(" calls "${header}")
set(declared "")
foreach(_call IN LISTS calls)
  string(REGEX REPLACE "^[ *](gisd_[a-z0-9_]+).*" "\\1" _name "${_call}")
  list(APPEND declared ${_name})
endforeach()
list(REMOVE_DUPLICATES declared)

execute_process(COMMAND "${NM}" -D --defined-only "${LIBRARY}"
  OUTPUT_VARIABLE symbols RESULT_VARIABLE nm_result)
if(NOT nm_result EQUAL 0)
  message(FATAL_ERROR "${NM} -D ${LIBRARY} failed (${nm_result})")
endif()

set(missing_in_header "")
foreach(_name IN LISTS required)
  if(NOT _name IN_LIST declared)
    list(APPEND missing_in_header ${_name})
  endif()
endforeach()
set(missing_in_library "")
foreach(_name IN LISTS declared required)
  if(NOT symbols MATCHES "[0-9a-f]+ T ${_name}\n")
    list(APPEND missing_in_library ${_name})
  endif()
endforeach()
list(REMOVE_DUPLICATES missing_in_library)

list(LENGTH declared n_declared)
if(missing_in_header OR missing_in_library)
  message(FATAL_ERROR "not declared in ${HEADER}: ${missing_in_header}\n"
    "not exported by ${LIBRARY}: ${missing_in_library}")
endif()
message(STATUS "all ${n_declared} functions of ${HEADER} are exported by ${LIBRARY}")
