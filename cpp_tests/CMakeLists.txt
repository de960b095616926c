# C++17 tests of the C API: meshes come in through OpenMesh, go through gisd's C ABI, and
# the results are checked against the mesh itself. Registered with ctest.

include(GoogleTest)

# CGAL ships its own FindOpenMesh.cmake, which shadows OpenMesh's package configuration
# once CGAL is on the module path: ask for the configuration file explicitly.
find_package(OpenMesh CONFIG REQUIRED)
# Debian's OpenMesh exports only a "None" configuration.
foreach(_target IN ITEMS OpenMeshCore OpenMeshTools)
  foreach(_config IN ITEMS RELEASE RELWITHDEBINFO MINSIZEREL DEBUG)
    set_property(TARGET ${_target} PROPERTY MAP_IMPORTED_CONFIG_${_config} None)
  endforeach()
endforeach()
# CGAL (with Eigen3) provides the jet-fitting reference of the curvature comparisons.
find_package(CGAL REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(GTest REQUIRED)

set(GISD_CGAL_DATA_DIR "${PROJECT_SOURCE_DIR}/data/cgal" CACHE PATH
  "Where scripts/fetch-cgal-data.sh puts CGAL's data set (meshes/, points_3/)")

# Fetches CGAL's data set before the tests that read it (does nothing when present).
add_test(NAME fetch_cgal_data
  COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/fetch-cgal-data.sh" "${GISD_CGAL_DATA_DIR}")
set_tests_properties(fetch_cgal_data PROPERTIES FIXTURES_SETUP cgal_data)

add_library(gisd_test_support STATIC test_support.cpp)
target_link_libraries(gisd_test_support PUBLIC OpenMeshCore OpenMeshTools GTest::gtest)
target_include_directories(gisd_test_support PUBLIC "${GISD_INCLUDE_DIR}")
# GCC 12 reports a false "may be used uninitialized" inside OpenMesh 9's property
# containers (OpenMesh::PropertyT<VectorT>::push_back) at -O2 and above.
target_compile_options(gisd_test_support PUBLIC -Wall -Wextra -Werror
  $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)

function(gisd_add_test name library)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE gisd_test_support ${library} GTest::gtest_main)
  gtest_discover_tests(${name}
    DISCOVERY_MODE PRE_TEST
    PROPERTIES
      ENVIRONMENT "GISD_CGAL_DATA=${GISD_CGAL_DATA_DIR}"
      FIXTURES_REQUIRED cgal_data)
endfunction()

# The mesh tests use the shared library, the bad-input tests the static one, so both
# imported targets are linked and exercised.
gisd_add_test(mesh_tests gisd::gisd)
gisd_add_test(bad_input_tests gisd::gisd_static)
# gisd.hpp, the C++ layer.
gisd_add_test(wrapper_tests gisd::gisd)

# Every function declared in include/gisd.h is exported by the shared library.
add_test(NAME exported_symbols
  COMMAND "${CMAKE_COMMAND}"
    -D "HEADER=${GISD_INCLUDE_DIR}/gisd.h"
    -D "LIBRARY=${GISD_SHARED_LIBRARY}"
    -D "NM=${CMAKE_NM}"
    -P "${CMAKE_CURRENT_SOURCE_DIR}/check_exports.cmake")

# gisd's curvature against CGAL's jet fitting: the comparison test and the benchmark (run by
# scripts/bench-curvature.sh, not registered with ctest).
include(CGAL_Eigen3_support)
add_library(gisd_curvature_support STATIC curvature_support.cpp)
target_link_libraries(gisd_curvature_support PUBLIC gisd_test_support gisd::gisd CGAL::CGAL
  CGAL::Eigen3_support)
gisd_add_test(curvature_cgal_tests gisd::gisd)
target_link_libraries(curvature_cgal_tests PRIVATE gisd_curvature_support)
add_executable(gisd_bench_curvature bench_curvature.cpp)
target_link_libraries(gisd_bench_curvature PRIVATE gisd_curvature_support)

# Every public header compiles on its own, as the first and only include of a translation
# unit: gisd.h as strict C99 and as C++17, gisd.hpp as C++17.
set(_strict -Wall -Wextra -Werror -pedantic -fsyntax-only)
add_test(NAME header_gisd_h_c99
  COMMAND "${CMAKE_C_COMPILER}" -std=c99 ${_strict} -x c "${GISD_INCLUDE_DIR}/gisd.h")
add_test(NAME header_gisd_h_cxx17
  COMMAND "${CMAKE_CXX_COMPILER}" -std=c++17 ${_strict} -x c++ "${GISD_INCLUDE_DIR}/gisd.h")
add_test(NAME header_gisd_hpp_cxx17
  COMMAND "${CMAKE_CXX_COMPILER}" -std=c++17 ${_strict} -x c++ "${GISD_INCLUDE_DIR}/gisd.hpp")

# `cmake --install` into a temporary prefix, then an out-of-tree consumer built against it
# with find_package(gisd) and with pkg-config (see install_test.cmake). Its PLY inputs: two of
# CGAL's (an ASCII mesh, an ASCII point cloud) and a binary scene from the gisd tool.
if(GISD_INSTALL)
  find_program(GISD_PKG_CONFIG NAMES pkg-config pkgconf REQUIRED)
  find_program(GISD_READELF NAMES readelf REQUIRED)
  set(_scene "${CMAKE_CURRENT_BINARY_DIR}/relief-rigid.ply")
  add_test(NAME scene_ply
    COMMAND "${GISD_RUST_LIBRARY_DIR}/gisd" --quiet scene relief-rigid --vertices 20000
            -o "${_scene}" --gt "${CMAKE_CURRENT_BINARY_DIR}/relief-rigid.gt.json")
  set_tests_properties(scene_ply PROPERTIES FIXTURES_SETUP scene_ply)
  add_test(NAME install_and_consume
    COMMAND "${CMAKE_COMMAND}"
      -D "BUILD_DIR=${PROJECT_BINARY_DIR}"
      -D "SOURCE_DIR=${PROJECT_SOURCE_DIR}"
      -D "WORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_test"
      -D "VERSION=${GISD_VERSION}"
      -D "SONAME=${GISD_SONAME}"
      -D "INCOMPATIBLE_VERSION=${GISD_NEXT_ABI_VERSION}"
      -D "C_COMPILER=${CMAKE_C_COMPILER}"
      -D "CXX_COMPILER=${CMAKE_CXX_COMPILER}"
      -D "PKG_CONFIG=${GISD_PKG_CONFIG}"
      -D "READELF=${GISD_READELF}"
      -D "PLY_FILES=${GISD_CGAL_DATA_DIR}/meshes/sphere.ply;${GISD_CGAL_DATA_DIR}/meshes/b9.ply;${_scene}"
      -P "${CMAKE_CURRENT_SOURCE_DIR}/install_test.cmake")
  set_tests_properties(install_and_consume PROPERTIES
    FIXTURES_REQUIRED "cgal_data;scene_ply" TIMEOUT 600)
endif()
