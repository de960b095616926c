# ctests of the MeshLab plugin: meshlabserver (the private MeshLab of meshlab_gisd_tree, under
# Xvfb) runs the .mlx scripts here on a CGAL data mesh and on a generated gisd scene, and
# gisd_meshlab_check compares the written PLY with gisd's C API.

add_executable(gisd_meshlab_check check_ply.cpp)
target_include_directories(gisd_meshlab_check PRIVATE "${PROJECT_SOURCE_DIR}/meshlab_plugin")
target_link_libraries(gisd_meshlab_check PRIVATE gisd::gisd)
target_compile_options(gisd_meshlab_check PRIVATE -Wall -Wextra -Werror)

set(_meshlabserver "${GISD_MESHLAB_TREE}/bin/meshlabserver")
set(_run bash "${CMAKE_CURRENT_SOURCE_DIR}/run-filter.sh")
set(_out "${CMAKE_CURRENT_BINARY_DIR}")
# fandisk_large: a CAD part with sharp creases (15843 vertices).
set(_cgal_mesh "${GISD_CGAL_DATA_DIR}/meshes/fandisk_large.off")
# elephant: an organic shape for the intrinsic preset's Gaussian-curvature peaks.
set(_cgal_organic "${GISD_CGAL_DATA_DIR}/meshes/elephant.off")
# relief-rigid: creases resolved at ε = 0.004 (what `gisd scene` prints), used by its scripts.
set(_scene "${_out}/relief-rigid.ply")
set(_scene_points "${_out}/relief-rigid-points.ply")

# The generated scenes (a mesh and a point cloud), by the gisd CLI that cargo builds with the
# tests (gisd_cargo).
add_test(NAME meshlab_scene
  COMMAND "${GISD_RUST_LIBRARY_DIR}/gisd" --quiet scene relief-rigid
          -o "${_scene}" --gt "${_out}/relief-rigid.gt.json")
add_test(NAME meshlab_scene_points
  COMMAND "${GISD_RUST_LIBRARY_DIR}/gisd" --quiet scene relief-rigid-points
          -o "${_scene_points}" --gt "${_out}/relief-rigid-points.gt.json")
# The symmetry test's scene: 100 000 vertices, three rigid leaves on a relief.
set(_scene_large "${_out}/relief-rigid-100k.ply")
set(_scene_large_truth "${_out}/relief-rigid-100k.gt.json")
add_test(NAME meshlab_scene_large
  COMMAND "${GISD_RUST_LIBRARY_DIR}/gisd" --quiet scene relief-rigid --vertices 100000
          -o "${_scene_large}" --gt "${_scene_large_truth}")
set_tests_properties(meshlab_scene meshlab_scene_points meshlab_scene_large
  PROPERTIES FIXTURES_SETUP meshlab_scene)

# name, input, script, fixtures, check arguments (after "gisd_meshlab_check MODE OUT.ply")
function(gisd_meshlab_test name input script fixture)
  set(output "${_out}/${name}.ply")
  set(check)
  if(ARGN)
    set(arguments ${ARGN})
    list(POP_FRONT arguments mode)
    set(check $<TARGET_FILE:gisd_meshlab_check> ${mode} "${output}" ${arguments})
  endif()
  add_test(NAME ${name}
    COMMAND ${_run} "${_meshlabserver}" "${input}" "${CMAKE_CURRENT_SOURCE_DIR}/${script}"
            "${output}" ${check})
  # xvfb-run -a picks a free display by probing: one MeshLab at a time.
  set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED ${fixture} RESOURCE_LOCK xvfb)
endfunction()

# Loading our plugin must not break MeshLab's own filters.
gisd_meshlab_test(meshlab_stock_filter "${_cgal_mesh}" stock-filter.mlx cgal_data)
gisd_meshlab_test(meshlab_curvature_cgal "${_cgal_mesh}" curvature.mlx cgal_data
  curvature k1)
gisd_meshlab_test(meshlab_features_cgal "${_cgal_mesh}" feature-lines.mlx cgal_data
  features)
gisd_meshlab_test(meshlab_curvature_scene "${_scene}" curvature-crease.mlx meshlab_scene
  curvature crease --preset isometric --scale 0.004 --seed 7 --mls-support 2.5)
gisd_meshlab_test(meshlab_curvature_points "${_scene_points}" curvature.mlx meshlab_scene
  curvature k1)
gisd_meshlab_test(meshlab_features_scene "${_scene}" feature-lines-scene.mlx meshlab_scene
  features --scale 0.004 --crease-seed-factor 2.5 --line-width 0.75)
gisd_meshlab_test(meshlab_peaks_cgal "${_cgal_organic}" feature-peaks.mlx cgal_data
  features --preset intrinsic)
gisd_meshlab_test(meshlab_symmetries_scene "${_scene_large}" detect-symmetries.mlx meshlab_scene
  symmetries "${_scene_large_truth}" --scale 0.004)

# gisd's errors end the filter cleanly with the message in MeshLab's log.
add_test(NAME meshlab_gisd_error
  COMMAND ${_run} --expect-error "gisd: GISD_STATUS_INVALID_ARGUMENT: .*scale"
          "${_meshlabserver}" "${_cgal_mesh}" "${CMAKE_CURRENT_SOURCE_DIR}/bad-scale.mlx"
          "${_out}/meshlab_gisd_error.ply")
set_tests_properties(meshlab_gisd_error PROPERTIES FIXTURES_REQUIRED cgal_data
  RESOURCE_LOCK xvfb)
