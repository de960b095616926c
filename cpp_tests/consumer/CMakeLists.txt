# A project outside gisd's tree that uses an installed gisd through its CMake package; built
# and run by ../install_test.cmake (see there).
cmake_minimum_required(VERSION 3.18)
project(gisd_consumer LANGUAGES C CXX)

# The version file refuses an ABI-incompatible request and accepts the installed version.
find_package(gisd ${GISD_INCOMPATIBLE_VERSION} QUIET)
if(gisd_FOUND)
  message(FATAL_ERROR "find_package(gisd ${GISD_INCOMPATIBLE_VERSION}) accepted ${gisd_VERSION}")
endif()
find_package(gisd ${GISD_EXPECTED_VERSION} EXACT REQUIRED)

add_executable(consumer_c consumer.c)
set_target_properties(consumer_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(consumer_c PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(consumer_c PRIVATE gisd::gisd m)

add_executable(consumer_static consumer.c)
set_target_properties(consumer_static PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_link_libraries(consumer_static PRIVATE gisd::gisd_static m)

add_executable(consumer_cpp consumer.cpp)
set_target_properties(consumer_cpp PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON
  CXX_EXTENSIONS OFF)
target_compile_options(consumer_cpp PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(consumer_cpp PRIVATE gisd::gisd)

add_executable(analyse_ply "${GISD_EXAMPLES_DIR}/analyse_ply.c")
set_target_properties(analyse_ply PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(analyse_ply PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(analyse_ply PRIVATE gisd::gisd)
