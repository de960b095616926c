# gisd: the Rust library (built by cargo) exposed to CMake users, and its C++ tests.
#
#   cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
#   cmake --build build -j2
#   ctest --test-dir build --output-on-failure
#
# Targets for consumers of this tree (add_subdirectory):
#   gisd::gisd         the shared library target/release/libgisd.so + include/
#   gisd::gisd_static  the static library target/release/libgisd.a + its system libraries
#
# Installing (libraries, headers, CMake package, gisd.pc; see cmake/GisdInstall.cmake):
#   cmake --install build --prefix /usr/local
cmake_minimum_required(VERSION 3.18)

include(cmake/GisdVersion.cmake)
project(gisd VERSION ${GISD_VERSION} LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GISD_BUILD_TESTS "Build the C++ tests (needs OpenMesh, CGAL, Eigen3, GoogleTest)" ON)

# Sanitizers for the C++ code (tests, and anything else built in this tree), e.g.
# -DGISD_SANITIZE=address,undefined (scripts/hardening.sh). The Rust library is linked in
# uninstrumented (stable Rust cannot build it with sanitizers), but AddressSanitizer still
# checks every access the C++ side makes to gisd's arrays and LeakSanitizer sees the Rust
# allocations too (they go through malloc). UndefinedBehaviorSanitizer findings abort.
set(GISD_SANITIZE "" CACHE STRING
  "Comma-separated -fsanitize= list for the C++ code, e.g. address,undefined (empty: off)")
if(GISD_SANITIZE)
  add_compile_options(-fsanitize=${GISD_SANITIZE} -fno-sanitize-recover=all
    -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${GISD_SANITIZE})
endif()

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(GisdRust)
include(GisdInstall)

if(GISD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(cpp_tests)
endif()

option(GISD_BUILD_MESHLAB_PLUGIN
  "Build the MeshLab 2020.09 filter plugin (needs scripts/meshlab-setup.sh)" OFF)
if(GISD_BUILD_MESHLAB_PLUGIN)
  add_subdirectory(meshlab_plugin)
endif()
