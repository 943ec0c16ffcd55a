cmake_minimum_required(VERSION 3.25)

# The version lives in include/scrubplan/version.hpp.
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/include/scrubplan/version.hpp" _sp_version_lines
     REGEX "#define SCRUBPLAN_VERSION_(MAJOR|MINOR|PATCH) ")
foreach(_sp_line IN LISTS _sp_version_lines)
  string(REGEX MATCH "SCRUBPLAN_VERSION_([A-Z]+) ([0-9]+)" _sp_m "${_sp_line}")
  set(_sp_${CMAKE_MATCH_1} "${CMAKE_MATCH_2}")
endforeach()

project(scrubplan
  VERSION ${_sp_MAJOR}.${_sp_MINOR}.${_sp_PATCH}
  DESCRIPTION "Back-scrubbing trajectory planning for bathing robots: B-splines, arc-length stepping, normals, RM-65"
  LANGUAGES CXX)

if(CMAKE_CXX_STANDARD LESS 17)
  message(FATAL_ERROR "scrubplan needs C++17 or later")
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Options default ON only when scrubplan is the top-level project (fmt/spdlog style).
if(PROJECT_IS_TOP_LEVEL)
  set(_sp_default ON)
else()
  set(_sp_default OFF)
endif()
option(SCRUBPLAN_BUILD_TESTS "Build the scrubplan tests" ${_sp_default})
option(SCRUBPLAN_BUILD_BENCH "Build the scrubplan benchmarks" ${_sp_default})
option(SCRUBPLAN_BUILD_EXAMPLES "Build the scrubplan examples" ${_sp_default})
option(SCRUBPLAN_BUILD_APPS "Build the scrubplan applications" ${_sp_default})
option(SCRUBPLAN_INSTALL "Generate the install target" ON)
# libFuzzer targets (fuzz/): clang only, the `fuzz` preset; off by default.
option(SCRUBPLAN_BUILD_FUZZ "Build the libFuzzer targets (clang)" OFF)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# Warnings for our own targets only: never pushed to consumers.
add_library(scrubplan_warnings INTERFACE)
target_compile_options(scrubplan_warnings INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion
    -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast -Werror>
  # GCC 12 at -O3 (bench/run.sh's Release build) reports a use after free inside Eigen's
  # aligned_free once the moves of std::vector<Eigen::VectorXd> are inlined (bench_streaming.cpp
  # through arm/timing.hpp): a diagnostic inside Eigen's header (ASan finds no such use in the suite).
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_GREATER_EQUAL:$<CXX_COMPILER_VERSION>,12>>:-Wno-use-after-free>)

# ---- scrubplan::core: the header-only templated core (Eigen only) -----------------------------
add_library(scrubplan_core INTERFACE)
add_library(scrubplan::core ALIAS scrubplan_core)
set_target_properties(scrubplan_core PROPERTIES EXPORT_NAME core)
target_compile_features(scrubplan_core INTERFACE cxx_std_17)
target_include_directories(scrubplan_core INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(scrubplan_core INTERFACE Eigen3::Eigen)

# ---- scrubplan::io: file formats (compiled) ----------------------------------------------------
# Debian packages behind the readers: liblzf-dev (PCD binary_compressed), libpng-dev,
# libtiff-dev (16-bit depth images), libtinyobjloader-dev (OBJ), libtinyxml2-dev (Kinect XML,
# URDF), nlohmann-json3-dev (JSON; header-only, kept out of the export).
find_package(nlohmann_json 3 REQUIRED)
find_package(liblzf 3 REQUIRED CONFIG)
find_package(PNG REQUIRED)
find_package(TIFF REQUIRED)
find_package(tinyobjloader REQUIRED CONFIG)  # Debian reports version "2rc10"
find_package(tinyxml2 REQUIRED CONFIG)
add_library(scrubplan_io
  src/io/csv.cpp
  src/io/spline_json.cpp
  src/io/pcd.cpp
  src/io/ply.cpp
  src/io/depth_image.cpp
  src/io/intrinsics.cpp
  src/io/obj.cpp
  src/io/pose_json.cpp
  src/io/trajectory.cpp
  src/io/frame_source.cpp)
add_library(scrubplan::io ALIAS scrubplan_io)
# The default scene's mesh (io::find_data_file): $SCRUBPLAN_DATA_DIR, <prefix>/share/scrubplan/data
# beside the program, or this source tree's data/.
set_source_files_properties(src/io/frame_source.cpp PROPERTIES COMPILE_DEFINITIONS
  SCRUBPLAN_SOURCE_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
set_target_properties(scrubplan_io PROPERTIES EXPORT_NAME io POSITION_INDEPENDENT_CODE ON)
target_include_directories(scrubplan_io PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(scrubplan_io
  PUBLIC scrubplan_core
  PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json> $<BUILD_INTERFACE:scrubplan_warnings>
    liblzf::liblzf PNG::PNG TIFF::TIFF tinyobjloader::tinyobjloader tinyxml2::tinyxml2)

# ---- scrubplan::robot: the RM-65 JSON/TCP codec, client and loopback simulator (compiled) -----
# POSIX sockets + poll(); nlohmann-json3 stays private (header-only, kept out of the export).
find_package(Threads REQUIRED)
add_library(scrubplan_robot
  src/robot/framing.cpp
  src/robot/protocol.cpp
  src/robot/realtime_push.cpp
  src/robot/arm_model.cpp
  src/robot/client.cpp
  src/robot/controller_info.cpp
  src/robot/sim_core.cpp
  src/robot/sim_info.cpp
  src/robot/sim_server.cpp
  src/robot/stream_sink.cpp
  src/robot/exec_log.cpp
  src/robot/controller_setup.cpp
  src/robot/live_tracking.cpp)
add_library(scrubplan::robot ALIAS scrubplan_robot)
set_target_properties(scrubplan_robot PROPERTIES EXPORT_NAME robot POSITION_INDEPENDENT_CODE ON)
target_include_directories(scrubplan_robot PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(scrubplan_robot
  PUBLIC scrubplan_core Threads::Threads
  PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json> $<BUILD_INTERFACE:scrubplan_warnings>)

if(SCRUBPLAN_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(SCRUBPLAN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SCRUBPLAN_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SCRUBPLAN_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

# ---- install / export --------------------------------------------------------------------------
if(SCRUBPLAN_INSTALL)
  install(DIRECTORY include/scrubplan DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(TARGETS scrubplan_core scrubplan_io scrubplan_robot EXPORT scrubplanTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  set(_sp_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/scrubplan)
  install(EXPORT scrubplanTargets NAMESPACE scrubplan:: DESTINATION ${_sp_cmake_dir})
  configure_package_config_file(cmake/scrubplanConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/scrubplanConfig.cmake INSTALL_DESTINATION ${_sp_cmake_dir})
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/scrubplanConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/scrubplanConfig.cmake
    ${CMAKE_CURRENT_BINARY_DIR}/scrubplanConfigVersion.cmake DESTINATION ${_sp_cmake_dir})
endif()

# URDF serial chains (issue 4, kinematics): tinyxml2 is already linked privately above.
target_sources(scrubplan_io PRIVATE src/io/urdf.cpp)
# Hand-eye pairs and calibrations as JSON (issue 4 §4).
target_sources(scrubplan_io PRIVATE src/io/hand_eye_json.cpp)

if(SCRUBPLAN_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
