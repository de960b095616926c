# `cmake --install` of gisd: the shared library under its SONAME, the static library, the
# public headers, a CMake package (find_package(gisd) -> gisd::gisd, gisd::gisd_static, with
# a version file) and the pkg-config file gisd.pc.
#
#   <prefix>/lib/libgisd.so.X.Y.Z, libgisd.so.ABI -> it, libgisd.so -> libgisd.so.ABI
#   <prefix>/lib/libgisd.a
#   <prefix>/include/gisd.h, gisd.hpp
#   <prefix>/lib/cmake/gisd/gisdConfig.cmake, gisdConfigVersion.cmake
#   <prefix>/lib/pkgconfig/gisd.pc
#
# Both package files locate the prefix relative to themselves, so the installed tree can be
# moved (or installed with `cmake --install build --prefix DIR`). GISD_INSTALL (default ON
# for a top-level build, OFF under add_subdirectory) turns the rules off.
#
# Needs GISD_VERSION, GISD_SONAME, GISD_VERSION_COMPATIBILITY (GisdVersion.cmake) and
# GISD_SHARED_LIBRARY, GISD_STATIC_LIBRARY, GISD_INCLUDE_DIR (GisdRust.cmake).

# Off by default when gisd is a subproject (add_subdirectory), so that the parent's install
# does not carry gisd unless asked to.
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(_gisd_top_level ON)
else()
  set(_gisd_top_level OFF)
endif()
option(GISD_INSTALL "Generate gisd's install rules" ${_gisd_top_level})
unset(_gisd_top_level)
if(NOT GISD_INSTALL)
  return()
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(GISD_REAL_NAME "libgisd.so.${GISD_VERSION}")
set(GISD_CMAKE_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/gisd" CACHE STRING
  "Where the CMake package of gisd is installed, relative to the prefix")
set(GISD_PKGCONFIG_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/pkgconfig" CACHE STRING
  "Where gisd.pc is installed, relative to the prefix")
set(_gisd_stage "${PROJECT_BINARY_DIR}/gisd-install")

# The shared library: the real file plus the usual symlink chain (made here, installed as
# symlinks).
install(PROGRAMS "${GISD_SHARED_LIBRARY}" DESTINATION "${CMAKE_INSTALL_LIBDIR}"
  RENAME "${GISD_REAL_NAME}")
file(MAKE_DIRECTORY "${_gisd_stage}")
file(CREATE_LINK "${GISD_REAL_NAME}" "${_gisd_stage}/${GISD_SONAME}" SYMBOLIC)
file(CREATE_LINK "${GISD_SONAME}" "${_gisd_stage}/libgisd.so" SYMBOLIC)
install(FILES "${_gisd_stage}/${GISD_SONAME}" "${_gisd_stage}/libgisd.so"
  DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(FILES "${GISD_STATIC_LIBRARY}" DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(FILES "${GISD_INCLUDE_DIR}/gisd.h" "${GISD_INCLUDE_DIR}/gisd.hpp"
  DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")

# CMake package.
configure_package_config_file("${CMAKE_CURRENT_LIST_DIR}/gisdConfig.cmake.in"
  "${_gisd_stage}/gisdConfig.cmake"
  INSTALL_DESTINATION "${GISD_CMAKE_INSTALL_DIR}"
  PATH_VARS CMAKE_INSTALL_LIBDIR CMAKE_INSTALL_INCLUDEDIR)
write_basic_package_version_file("${_gisd_stage}/gisdConfigVersion.cmake"
  VERSION "${GISD_VERSION}"
  COMPATIBILITY ${GISD_VERSION_COMPATIBILITY})
install(FILES "${_gisd_stage}/gisdConfig.cmake" "${_gisd_stage}/gisdConfigVersion.cmake"
  DESTINATION "${GISD_CMAKE_INSTALL_DIR}")

# pkg-config: the prefix is found from the .pc file's own folder (${pcfiledir}).
file(RELATIVE_PATH GISD_PC_PREFIX_FROM_PCDIR
  "/prefix/${GISD_PKGCONFIG_INSTALL_DIR}" "/prefix")
configure_file("${PROJECT_SOURCE_DIR}/gisd.pc.in" "${_gisd_stage}/gisd.pc" @ONLY)
install(FILES "${_gisd_stage}/gisd.pc" DESTINATION "${GISD_PKGCONFIG_INSTALL_DIR}")
unset(_gisd_stage)
