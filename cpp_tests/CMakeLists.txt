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

# Every function declared in include/gisd.h is exported by the shared library.
add_test(NAME exported_symbols
  COMMAND "${CMAKE_COMMAND}"
    -D "HEADER=${GISD_INCLUDE_DIR}/gisd.h"
    -D "LIBRARY=${GISD_SHARED_LIBRARY}"
    -D "NM=${CMAKE_NM}"
    -P "${CMAKE_CURRENT_SOURCE_DIR}/check_exports.cmake")
