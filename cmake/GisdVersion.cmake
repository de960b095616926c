# The version of the crate (Cargo.toml's [package] version), read before project() so that
# PROJECT_VERSION, the CMake package's version file and gisd.pc can never drift from it.
#
# Defines:
#   GISD_VERSION          e.g. "0.1.0"
#   GISD_ABI_VERSION      the SONAME's version: MAJOR, or 0.MINOR before 1.0 (the rule of
#                         build.rs, which sets the SONAME)
#   GISD_SONAME           e.g. "libgisd.so.0.1"
#   GISD_VERSION_COMPATIBILITY  write_basic_package_version_file's rule matching the ABI
#   GISD_NEXT_ABI_VERSION the first version with another ABI (e.g. "0.2"), for tests

file(READ "${CMAKE_CURRENT_LIST_DIR}/../Cargo.toml" _gisd_cargo_toml)
# The first `version = "..."` line is [package]'s: Cargo.toml starts with that table.
if(NOT _gisd_cargo_toml MATCHES "\nversion = \"([0-9]+)\\.([0-9]+)\\.([0-9]+)\"")
  message(FATAL_ERROR "cannot find the package version in Cargo.toml")
endif()
set(GISD_VERSION "${CMAKE_MATCH_1}.${CMAKE_MATCH_2}.${CMAKE_MATCH_3}")
if(CMAKE_MATCH_1 EQUAL 0)
  set(GISD_ABI_VERSION "0.${CMAKE_MATCH_2}")
  set(GISD_VERSION_COMPATIBILITY SameMinorVersion)
  math(EXPR _gisd_next "${CMAKE_MATCH_2} + 1")
  set(GISD_NEXT_ABI_VERSION "0.${_gisd_next}")
else()
  set(GISD_ABI_VERSION "${CMAKE_MATCH_1}")
  set(GISD_VERSION_COMPATIBILITY SameMajorVersion)
  math(EXPR _gisd_next "${CMAKE_MATCH_1} + 1")
  set(GISD_NEXT_ABI_VERSION "${_gisd_next}.0")
endif()
unset(_gisd_next)
set(GISD_SONAME "libgisd.so.${GISD_ABI_VERSION}")
unset(_gisd_cargo_toml)
