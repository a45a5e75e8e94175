cmake_minimum_required(VERSION 3.25)
project(fdml VERSION 0.1.0 LANGUAGES CXX
  DESCRIPTION "Certified robot localization from a few distance measurements"
  HOMEPAGE_URL "https://github.com/fdml/fdml")

option(FDML_BUILD_TESTS "Build the unit and verification tests" OFF)
option(FDML_WITH_OPENCL "Build the OpenCL backend of the heuristic's corner sampler (if OpenCL is found)" ON)
option(FDML_WITH_PYTHON "Build the Python module" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_CXX_FLAGS_RELEASE "-O3")  # assertions stay on (FDML_ASSERT); never -ffast-math
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

include(GNUInstallDirs)
find_package(CGAL REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(PNG REQUIRED)
find_library(MPFI_LIBRARY mpfi REQUIRED)
find_library(MPFR_LIBRARY mpfr REQUIRED)
find_library(GMP_LIBRARY gmp REQUIRED)
find_library(GMPXX_LIBRARY gmpxx REQUIRED)
find_path(MPFI_INCLUDE_DIR mpfi.h REQUIRED)

# The certified arithmetic sets x86-64 SSE rounding control (MXCSR) and relies on CGAL's
# Interval_nt barriers for it (proofs/01 F3); no other target has been checked.
if(NOT CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  message(FATAL_ERROR "fdml's certified arithmetic is written and tested for x86-64 (SSE rounding control) only; "
                      "CMAKE_SYSTEM_PROCESSOR is '${CMAKE_SYSTEM_PROCESSOR}'")
endif()
# The interval code needs the compiler to respect the dynamic rounding mode.
set(FDML_STRICT_FP_FLAGS -frounding-math -fno-fast-math -ffp-contract=off)

add_library(fdml
  src/error.cpp
  src/geometry/predicates.cpp
  src/geometry/workspace.cpp
  src/geometry/ray_shooter.cpp
  src/geometry/scene_generator.cpp
  src/geometry/pixel_rings.cpp
  src/geometry/map_interval.cpp
  src/interval/rounding.cpp
  src/interval/trig_table.cpp
  src/cspace/grid.cpp
  src/cspace/enclosure.cpp
  src/cspace/refine.cpp
  src/cspace/list_index.cpp
  src/cspace/reach_table.cpp
  src/cspace/edge_grid.cpp
  src/cspace/dense.cpp
  src/cspace/heuristic.cpp
  src/cloud/voxel_cloud.cpp
  src/localize/localizer.cpp
  src/localize/polish.cpp
  src/localize/estimates.cpp
  src/localize/suggest.cpp
  src/localize/session.cpp
  src/io/poly.cpp
  src/io/wkt.cpp
  src/io/measurements_json.cpp
  src/io/result_json.cpp
  src/io/render.cpp
  src/io/occupancy_yaml.cpp
)
add_library(fdml::fdml ALIAS fdml)
# The enclosure's interval operations are where classification spends its time. That file is
# built with a high inline limit and CGAL_NDEBUG, which drops CGAL's own validity assertions inside
# every interval operation (an interval whose lower end exceeds its upper one; FDML_ASSERT stays
# on). With CGAL's assertions GCC kept the interval constructor, its products and clip() out of
# line; without them the answers are the same bytes and the lab scan's median at n = 200 fell from
# 27-32 ms to 15-20 ms (bench/RESULTS.md, 2026-12-20). The sanitizer builds (scripts/sanitize)
# compile at -O1, so there the file is -O3 as well, and without use-after-scope poisoning, which
# otherwise writes the shadow of every interval local (CGAL keeps them in memory) on each call;
# heap, global and stack-overflow checks and UBSan stay. Measured under ASan on LabTest.ZeroReadings*
# pinned to one core, before E9 was restored: 37 s with -O3 alone, 20 s with CGAL_NDEBUG, 5 s with
# both (9 s with E9).
if(CMAKE_BUILD_TYPE STREQUAL "Sanitize")
  set_source_files_properties(src/cspace/enclosure.cpp PROPERTIES COMPILE_OPTIONS
                              "-O3;-finline-limit=2000;-fno-sanitize-address-use-after-scope" COMPILE_DEFINITIONS CGAL_NDEBUG)
else()
  set_source_files_properties(src/cspace/enclosure.cpp PROPERTIES COMPILE_OPTIONS "-finline-limit=2000"
                              COMPILE_DEFINITIONS CGAL_NDEBUG)
endif()
set(FDML_HAVE_OPENCL OFF)
if(FDML_WITH_OPENCL)
  find_package(OpenCL QUIET)
  if(OpenCL_FOUND)
    target_sources(fdml PRIVATE src/opencl/corner_sampler.cpp)
    target_compile_definitions(fdml PRIVATE FDML_HAVE_OPENCL)
    target_link_libraries(fdml PRIVATE OpenCL::OpenCL)
    set(FDML_HAVE_OPENCL ON)
  else()
    message(STATUS "fdml: OpenCL not found, building without the OpenCL backend")
  endif()
endif()
target_include_directories(fdml PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${PROJECT_SOURCE_DIR}/src ${MPFI_INCLUDE_DIR})
target_link_libraries(fdml PRIVATE CGAL::CGAL nlohmann_json::nlohmann_json yaml-cpp PNG::PNG
  ${MPFI_LIBRARY} ${MPFR_LIBRARY} ${GMPXX_LIBRARY} ${GMP_LIBRARY} PUBLIC TBB::tbb)
target_compile_options(fdml PRIVATE ${FDML_STRICT_FP_FLAGS} -Wall -Wextra)

add_executable(fdml_cli src/cli/main.cpp src/cli/bench.cpp)
set_target_properties(fdml_cli PROPERTIES OUTPUT_NAME fdml)
target_include_directories(fdml_cli PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(fdml_cli PRIVATE fdml::fdml CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(fdml_cli PRIVATE -Wall -Wextra)
# The bundled maps, found beside the executable (share/fdml next to bin/): the build tree mirrors
# the installed layout, so nothing points back into the source tree.
add_custom_target(fdml_data ALL
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${PROJECT_SOURCE_DIR}/data/maps ${PROJECT_BINARY_DIR}/share/fdml/maps
  COMMENT "Copying the bundled maps to share/fdml")
add_dependencies(fdml_cli fdml_data)

# ROS 1 (Debian's roscpp, tf2 and rosbag): the node fdml_node, and `fdml localize --bag`. Their
# message headers compile as C++17 only, so those files are C++17 and reach fdml through
# src/ros/bridge.hpp, which holds types of the standard library only.
set(FDML_WITH_ROS AUTO CACHE STRING "Build the ROS 1 node and the bag reader: AUTO (when found), ON or OFF")
set(FDML_HAVE_ROS OFF)
if(NOT FDML_WITH_ROS STREQUAL "OFF")
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    pkg_check_modules(FDML_ROSCPP QUIET IMPORTED_TARGET roscpp tf2_ros)
  endif()
  find_library(FDML_ROSBAG_STORAGE_LIBRARY rosbag_storage)
  find_library(FDML_ROSLZ4_LIBRARY roslz4)
  find_library(FDML_CONSOLE_BRIDGE_LIBRARY console_bridge)
  find_path(FDML_ROS_MSGS_INCLUDE_DIR sensor_msgs/LaserScan.h)
  find_path(FDML_ROS_NAV_INCLUDE_DIR nav_msgs/OccupancyGrid.h)
  find_path(FDML_ROS_SRVS_INCLUDE_DIR std_srvs/Trigger.h)
  find_path(FDML_ROSBAG_INCLUDE_DIR rosbag/bag.h)
  # rosbag/bag.h includes Debian's (ROS 2 era) pluginlib, which includes class_loader and rcpputils.
  find_path(FDML_PLUGINLIB_INCLUDE_DIR pluginlib/class_loader.hpp PATH_SUFFIXES pluginlib)
  find_path(FDML_CLASS_LOADER_INCLUDE_DIR class_loader/multi_library_class_loader.hpp PATH_SUFFIXES class_loader)
  find_path(FDML_RCPPUTILS_INCLUDE_DIR rcpputils/shared_library.hpp PATH_SUFFIXES rcpputils)
  find_path(FDML_RCUTILS_INCLUDE_DIR rcutils/types.h PATH_SUFFIXES rcutils)
  find_path(FDML_AMENT_INDEX_INCLUDE_DIR ament_index_cpp/get_package_prefix.hpp PATH_SUFFIXES ament_index_cpp)
  set(FDML_ROS_PARTS FDML_ROSCPP_FOUND FDML_ROSBAG_STORAGE_LIBRARY FDML_ROSLZ4_LIBRARY FDML_CONSOLE_BRIDGE_LIBRARY
      FDML_ROS_MSGS_INCLUDE_DIR FDML_ROS_NAV_INCLUDE_DIR FDML_ROS_SRVS_INCLUDE_DIR FDML_ROSBAG_INCLUDE_DIR
      FDML_PLUGINLIB_INCLUDE_DIR FDML_CLASS_LOADER_INCLUDE_DIR FDML_RCPPUTILS_INCLUDE_DIR FDML_RCUTILS_INCLUDE_DIR
      FDML_AMENT_INDEX_INCLUDE_DIR)
  set(FDML_ROS_MISSING "")
  foreach(part IN LISTS FDML_ROS_PARTS)
    if(NOT ${part})
      list(APPEND FDML_ROS_MISSING ${part})
    endif()
  endforeach()
  if(FDML_ROS_MISSING STREQUAL "")
    set(FDML_HAVE_ROS ON)
  elseif(FDML_WITH_ROS STREQUAL "ON")
    message(FATAL_ERROR "fdml: FDML_WITH_ROS=ON but ROS 1 parts are missing: ${FDML_ROS_MISSING} (scripts/install-deps --with-ros)")
  else()
    message(STATUS "fdml: ROS 1 not found (${FDML_ROS_MISSING}); building without fdml_node and --bag")
  endif()
endif()
if(FDML_HAVE_ROS)
  add_library(fdml_ros_bridge STATIC src/ros/bridge.cpp)
  target_include_directories(fdml_ros_bridge PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(fdml_ros_bridge PRIVATE fdml::fdml)
  target_compile_options(fdml_ros_bridge PRIVATE -Wall -Wextra)

  add_library(fdml_rosbag STATIC src/ros/bag_reader.cpp)
  set_target_properties(fdml_rosbag PROPERTIES CXX_STANDARD 17)
  target_include_directories(fdml_rosbag PRIVATE ${FDML_ROSBAG_INCLUDE_DIR} ${FDML_PLUGINLIB_INCLUDE_DIR}
    ${FDML_CLASS_LOADER_INCLUDE_DIR} ${FDML_RCPPUTILS_INCLUDE_DIR} ${FDML_RCUTILS_INCLUDE_DIR} ${FDML_AMENT_INDEX_INCLUDE_DIR})
  target_link_libraries(fdml_rosbag PUBLIC fdml_ros_bridge ${FDML_ROSBAG_STORAGE_LIBRARY} ${FDML_ROSLZ4_LIBRARY}
    PkgConfig::FDML_ROSCPP ${FDML_CONSOLE_BRIDGE_LIBRARY})
  target_compile_options(fdml_rosbag PRIVATE -Wall -Wextra)
  target_link_libraries(fdml_cli PRIVATE fdml_rosbag)
  target_compile_definitions(fdml_cli PRIVATE FDML_HAVE_ROSBAG)

  add_executable(fdml_node src/ros/fdml_node.cpp)
  set_target_properties(fdml_node PROPERTIES CXX_STANDARD 17)
  target_link_libraries(fdml_node PRIVATE fdml_ros_bridge fdml::fdml PkgConfig::FDML_ROSCPP)
  target_compile_options(fdml_node PRIVATE -Wall -Wextra)
  # Where roslaunch finds it (Debian's ROS layout: lib/PKG/NODE, share/PKG/package.xml).
  install(TARGETS fdml_node RUNTIME DESTINATION lib/fdml)
  install(FILES src/ros/package.xml DESTINATION ${CMAKE_INSTALL_DATADIR}/fdml)
  install(FILES src/ros/fdml.launch DESTINATION ${CMAKE_INSTALL_DATADIR}/fdml/launch)
endif()

# A man page made from --help and --version (help2man, when installed).
find_program(HELP2MAN_EXECUTABLE help2man)
if(HELP2MAN_EXECUTABLE)
  add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/share/man/man1/fdml.1
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/share/man/man1
    COMMAND ${HELP2MAN_EXECUTABLE} --no-info --no-discard-stderr --section 1 --version-string "fdml ${PROJECT_VERSION}"
            --name "certified robot localization from a few distance measurements"
            --output ${PROJECT_BINARY_DIR}/share/man/man1/fdml.1 $<TARGET_FILE:fdml_cli>
    DEPENDS fdml_cli VERBATIM)
  add_custom_target(fdml_man ALL DEPENDS ${PROJECT_BINARY_DIR}/share/man/man1/fdml.1)
  install(FILES ${PROJECT_BINARY_DIR}/share/man/man1/fdml.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
endif()

if(FDML_WITH_PYTHON)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(fdml_python src/python/module.cpp)
  set_target_properties(fdml_python PROPERTIES OUTPUT_NAME fdml LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
  target_link_libraries(fdml_python PRIVATE fdml::fdml)
  # Where Debian's python3 looks (under /usr); under another prefix, add it to PYTHONPATH.
  set(FDML_PYTHON_INSTALL_DIR "lib/python3/dist-packages" CACHE STRING "Install folder of the Python module, relative to the prefix")
  install(TARGETS fdml_python LIBRARY DESTINATION ${FDML_PYTHON_INSTALL_DIR})
endif()

# Install: headers, library, executable and a relocatable package config.
include(CMakePackageConfigHelpers)
install(TARGETS fdml EXPORT fdmlTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS fdml_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/fdml DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(FDML_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/fdml)
install(EXPORT fdmlTargets NAMESPACE fdml:: DESTINATION ${FDML_CMAKE_DIR})
if(NOT DEFINED BUILD_SHARED_LIBS)
  set(BUILD_SHARED_LIBS OFF)
endif()
configure_package_config_file(cmake/fdmlConfig.cmake.in ${PROJECT_BINARY_DIR}/fdmlConfig.cmake
  INSTALL_DESTINATION ${FDML_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/fdmlConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/fdmlConfig.cmake ${PROJECT_BINARY_DIR}/fdmlConfigVersion.cmake
  DESTINATION ${FDML_CMAKE_DIR})
install(DIRECTORY data/maps DESTINATION ${CMAKE_INSTALL_DATADIR}/fdml)
install(FILES LICENSE README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
# pkg-config: a static libfdml lists what it links against; the prefix is found from the .pc
# file's own folder, so the file is right under any prefix (the .deb's /usr included).
set(FDML_PC_LIBS "-lmpfi -lmpfr -lgmpxx -lgmp -lyaml-cpp -lpng -lz")
if(FDML_HAVE_OPENCL)
  string(APPEND FDML_PC_LIBS " -lOpenCL")
endif()
file(RELATIVE_PATH FDML_PC_TO_PREFIX "/prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/prefix")
configure_file(cmake/fdml.pc.in ${PROJECT_BINARY_DIR}/fdml.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/fdml.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# cpack -G DEB: a Debian package of the library, headers, tool, maps and Python module. It needs
# the -dev packages that find_package(fdml) and pkg-config resolve (a static library).
set(CPACK_PACKAGE_NAME fdml)
set(CPACK_PACKAGE_VENDOR "the fdml developers")
set(CPACK_PACKAGE_CONTACT "fdml developers <fdml@example.org>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_RESOURCE_FILE_LICENSE ${PROJECT_SOURCE_DIR}/LICENSE)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS
  "libtbb-dev, libgmp-dev, libmpfr-dev, libmpfi-dev, libyaml-cpp-dev, libpng-dev, zlib1g-dev, libcgal-dev, nlohmann-json3-dev, pkg-config")
if(FDML_HAVE_OPENCL)
  string(APPEND CPACK_DEBIAN_PACKAGE_DEPENDS ", ocl-icd-opencl-dev")
endif()
if(FDML_WITH_PYTHON)
  string(APPEND CPACK_DEBIAN_PACKAGE_DEPENDS ", python3")
endif()
include(CPack)

if(FDML_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(fdml_benchmarks bench/bench_ray_shooter.cpp bench/bench_suggest.cpp bench/bench_heading_table.cpp)
  target_link_libraries(fdml_benchmarks PRIVATE fdml::fdml benchmark::benchmark)
  target_compile_definitions(fdml_benchmarks PRIVATE FDML_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
endif()
