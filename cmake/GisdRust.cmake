# Builds the Rust crate with cargo and exposes it as imported targets.
#
# cargo runs on every build (a no-op of well under a second when nothing changed; cargo
# itself tracks the Rust sources), always with the release profile, into the repository's
# own target/ folder, so `cargo test --release` and this build share one set of artifacts.
#
# Defines:
#   gisd_cargo         custom target running `cargo build --release --lib` (plus `--tests`
#                      when GISD_BUILD_TESTS is on) and making the SONAME symlink
#   gisd::gisd         imported shared library (libgisd.so) with include/ as its interface
#   gisd::gisd_static  imported static library (libgisd.a) with the system libraries Rust's
#                      standard library needs
#   GISD_SHARED_LIBRARY, GISD_STATIC_LIBRARY, GISD_INCLUDE_DIR  the built files' paths
#
# Needs GISD_SONAME (cmake/GisdVersion.cmake).

find_program(GISD_CARGO cargo
  HINTS "$ENV{CARGO_HOME}/bin" "$ENV{HOME}/.cargo/bin"
  DOC "cargo, the Rust build tool"
  REQUIRED)

set(GISD_CARGO_TARGET_DIR "${PROJECT_SOURCE_DIR}/target" CACHE PATH
  "cargo's target folder (shared with plain cargo commands run in the repository)")
set(GISD_RUST_LIBRARY_DIR "${GISD_CARGO_TARGET_DIR}/release")
set(GISD_SHARED_LIBRARY "${GISD_RUST_LIBRARY_DIR}/${CMAKE_SHARED_LIBRARY_PREFIX}gisd${CMAKE_SHARED_LIBRARY_SUFFIX}")
set(GISD_STATIC_LIBRARY "${GISD_RUST_LIBRARY_DIR}/${CMAKE_STATIC_LIBRARY_PREFIX}gisd${CMAKE_STATIC_LIBRARY_SUFFIX}")
set(GISD_INCLUDE_DIR "${PROJECT_SOURCE_DIR}/include")

# With the tests on, the Rust tests are built too: that resolves the crate's features with
# its dev-dependencies (cbindgen turns on more features of shared crates such as serde), the
# same way `cargo test --release` does, so the two share one build of the library instead
# of rebuilding it for each other. Without tests, consumers get the plain library build.
set(GISD_CARGO_TARGETS --lib)
if(GISD_BUILD_TESTS)
  list(APPEND GISD_CARGO_TARGETS --tests)
endif()
list(JOIN GISD_CARGO_TARGETS " " _gisd_cargo_targets_text)

# Programs linked against the shared library ask for it by its SONAME (set by build.rs),
# which cargo does not create: a symlink next to it provides that name in the build tree.
set(GISD_SONAME_LINK "${GISD_RUST_LIBRARY_DIR}/${GISD_SONAME}")

add_custom_target(gisd_cargo ALL
  COMMAND "${GISD_CARGO}" build --release ${GISD_CARGO_TARGETS}
          --target-dir "${GISD_CARGO_TARGET_DIR}"
  COMMAND "${CMAKE_COMMAND}" -E create_symlink
          "${CMAKE_SHARED_LIBRARY_PREFIX}gisd${CMAKE_SHARED_LIBRARY_SUFFIX}" "${GISD_SONAME_LINK}"
  WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}"
  BYPRODUCTS "${GISD_SHARED_LIBRARY}" "${GISD_STATIC_LIBRARY}" "${GISD_SONAME_LINK}"
  COMMENT "cargo build --release ${_gisd_cargo_targets_text}"
  USES_TERMINAL
  VERBATIM)

find_package(Threads REQUIRED)

add_library(gisd::gisd SHARED IMPORTED GLOBAL)
set_target_properties(gisd::gisd PROPERTIES
  IMPORTED_LOCATION "${GISD_SHARED_LIBRARY}"
  IMPORTED_SONAME "${GISD_SONAME}"
  INTERFACE_INCLUDE_DIRECTORIES "${GISD_INCLUDE_DIR}")
add_dependencies(gisd::gisd gisd_cargo)

add_library(gisd::gisd_static STATIC IMPORTED GLOBAL)
set_target_properties(gisd::gisd_static PROPERTIES
  IMPORTED_LOCATION "${GISD_STATIC_LIBRARY}"
  INTERFACE_INCLUDE_DIRECTORIES "${GISD_INCLUDE_DIR}"
  # What `rustc --print native-static-libs` lists for the standard library on Linux
  # (libc and libgcc_s come with every C/C++ link anyway).
  INTERFACE_LINK_LIBRARIES "Threads::Threads;${CMAKE_DL_LIBS};m")
add_dependencies(gisd::gisd_static gisd_cargo)
