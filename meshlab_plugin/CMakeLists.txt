# MeshLab filter plugin (libfilter_gisd.so) for Debian's MeshLab 2020.09, and its tests.
#
# Needs what scripts/meshlab-setup.sh installs and unpacks: MeshLab itself (the program and
# libmeshlab-common.so), Qt 5, GLEW, Eigen, and MeshLab's source package for the headers
# Debian does not ship (GISD_MESHLAB_SOURCE_DIR).
#
# Targets:
#   filter_gisd            the plugin (gisd linked statically: one self-contained file)
#   meshlab_gisd_tree      a private MeshLab in ${GISD_MESHLAB_TREE}: bin/meshlab and
#                          bin/meshlabserver with the system plugins plus ours, no write into
#                          system folders (see private-meshlab.sh)
#   gisd_meshlab_check     compares meshlabserver's output PLY with the C API (the ctests)
# Install: `cmake --install BUILD --component meshlab_plugin` puts the plugin into
# ${GISD_MESHLAB_PLUGIN_INSTALL_DIR}, the folder Debian's meshlab reads with prefix /usr.

set(GISD_MESHLAB_SOURCE_DIR "${CMAKE_BINARY_DIR}/meshlab-source" CACHE PATH
  "Debian's meshlab source package unpacked (scripts/meshlab-setup.sh): src/common, vcglib")
set(GISD_MESHLAB_LIBRARY_DIR "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/meshlab" CACHE PATH
  "Folder of the installed libmeshlab-common.so and plugins/")
# MeshLab loads plugins from ../lib/<multiarch>/meshlab/plugins seen from its executable:
# with CMAKE_INSTALL_PREFIX=/usr this is Debian's plugin folder.
set(GISD_MESHLAB_PLUGIN_INSTALL_DIR "lib/${CMAKE_LIBRARY_ARCHITECTURE}/meshlab/plugins"
  CACHE STRING "Install destination of the plugin, relative to CMAKE_INSTALL_PREFIX")
set(GISD_MESHLAB_TREE "${CMAKE_CURRENT_BINARY_DIR}/meshlab" CACHE PATH
  "Where the meshlab_gisd_tree target makes the private MeshLab the tests run")

if(NOT EXISTS "${GISD_MESHLAB_SOURCE_DIR}/src/common/interfaces.h")
  message(FATAL_ERROR "MeshLab headers not found in GISD_MESHLAB_SOURCE_DIR "
    "(${GISD_MESHLAB_SOURCE_DIR}); run: bash scripts/meshlab-setup.sh ${GISD_MESHLAB_SOURCE_DIR}")
endif()
find_library(GISD_MESHLAB_COMMON meshlab-common PATHS "${GISD_MESHLAB_LIBRARY_DIR}"
  NO_DEFAULT_PATH REQUIRED)
find_program(GISD_MESHLABSERVER meshlabserver REQUIRED)
find_program(GISD_XVFB_RUN xvfb-run REQUIRED)
find_package(Qt5 5.12 REQUIRED COMPONENTS Core Gui Widgets OpenGL Xml XmlPatterns)
find_package(GLEW REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenGL REQUIRED COMPONENTS OpenGL)

# Debian built MeshLab with assertions on; its headers' inline code must match.
foreach(_config IN ITEMS RELEASE RELWITHDEBINFO MINSIZEREL)
  string(REPLACE "-DNDEBUG" "" CMAKE_CXX_FLAGS_${_config} "${CMAKE_CXX_FLAGS_${_config}}")
endforeach()

add_library(filter_gisd MODULE filter_gisd.cpp filter_gisd.h gisd_mesh.cpp gisd_mesh.h
  vertex_grid.cpp vertex_grid.h feature_style.h symmetry_style.h)
set_target_properties(filter_gisd PROPERTIES
  AUTOMOC ON
  # MeshLab 2020.09 and vcglib are C++14 code with GNU extensions.
  CXX_STANDARD 14
  CXX_EXTENSIONS ON
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
target_compile_definitions(filter_gisd PRIVATE MESHLAB_SCALAR=float)
# MeshLab's and vcglib's headers are not ours: no warnings from them.
target_include_directories(filter_gisd SYSTEM PRIVATE
  "${GISD_MESHLAB_SOURCE_DIR}/src" "${GISD_MESHLAB_SOURCE_DIR}/vcglib")
target_compile_options(filter_gisd PRIVATE -Wall -Wextra -Werror)
target_link_libraries(filter_gisd PRIVATE gisd::gisd_static "${GISD_MESHLAB_COMMON}"
  Qt5::Core Qt5::Gui Qt5::Widgets Qt5::OpenGL Qt5::Xml Qt5::XmlPatterns GLEW::GLEW
  OpenGL::GL Eigen3::Eigen)
# Every symbol resolved at link time; gisd's symbols stay inside the plugin.
target_link_options(filter_gisd PRIVATE -Wl,--no-undefined -Wl,--exclude-libs,ALL)

install(TARGETS filter_gisd LIBRARY DESTINATION "${GISD_MESHLAB_PLUGIN_INSTALL_DIR}"
  COMPONENT meshlab_plugin)

add_custom_target(meshlab_gisd_tree ALL
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/private-meshlab.sh" "${GISD_MESHLAB_TREE}"
          "$<TARGET_FILE:filter_gisd>"
  DEPENDS filter_gisd "${CMAKE_CURRENT_SOURCE_DIR}/private-meshlab.sh"
  COMMENT "Private MeshLab with the gisd plugin in ${GISD_MESHLAB_TREE}"
  VERBATIM)

if(GISD_BUILD_TESTS)
  add_subdirectory(tests)
endif()
