# bench/ — Google Benchmark suite for the curve core (see docs/PERFORMANCE.md, bench/run.sh).
#
# One executable, scrubplan-bench, with one source file per hot module. The peers that can live
# in the same binary (Eigen's unsupported Splines module; PCL's PCD reader and normal estimators
# when PCL is installed) are timed beside our code; SciPy is timed by bench/scipy_fit.py on the
# same data.
find_package(benchmark REQUIRED)

add_executable(scrubplan-bench
  bench_bspline.cpp
  bench_interpolation.cpp
  bench_arc_length.cpp
  bench_tool_frame.cpp
  bench_virtual_camera.cpp
  bench_io_cloud.cpp
  bench_normals.cpp
  bench_plan.cpp)
target_link_libraries(scrubplan-bench PRIVATE
  scrubplan::core
  scrubplan::io
  benchmark::benchmark_main
  scrubplan_warnings)
target_include_directories(scrubplan-bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(scrubplan-bench PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
  SCRUBPLAN_BENCH_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}")

# A smoke run in the test suite (timings are never asserted): the binary starts, and a few
# benchmarks complete with a small time budget.
if(SCRUBPLAN_BUILD_TESTS)
  add_test(NAME bench.smoke COMMAND scrubplan-bench "--benchmark_filter=BM_Fit/scrubplan/50$"
    --benchmark_min_time=0.01)
  set_tests_properties(bench.smoke PROPERTIES LABELS bench)
endif()

# PCL (optional: CI has no PCL; Debian libpcl-dev): bench_io_cloud times pcl::io::loadPCDFile,
# bench_normals PCL's NormalEstimation and IntegralImageNormalEstimation on the same cloud. On
# Debian 12, find_package(PCL) fails inside VTK unless C is enabled and MPI::MPI_C found first.
include(CheckLanguage)
check_language(C)
if(CMAKE_C_COMPILER)
  enable_language(C)
  find_package(MPI QUIET COMPONENTS C)
  find_package(PCL 1.10 QUIET COMPONENTS common io search kdtree features)
endif()
if(PCL_FOUND)
  message(STATUS "scrubplan: PCL ${PCL_VERSION} found; the benches time PCL beside scrubplan")
  target_link_libraries(scrubplan-bench PRIVATE pcl_common pcl_io pcl_search pcl_kdtree pcl_features)
  target_compile_definitions(scrubplan-bench PRIVATE SCRUBPLAN_BENCH_HAVE_PCL=1)
endif()

# scrubplan-accuracy: the normal-accuracy study of docs/ACCURACY.md (not a timing benchmark).
add_executable(scrubplan-accuracy accuracy_normals.cpp)
target_link_libraries(scrubplan-accuracy PRIVATE scrubplan::core scrubplan::io scrubplan_warnings)
target_compile_definitions(scrubplan-accuracy PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
if(PCL_FOUND)
  target_link_libraries(scrubplan-accuracy PRIVATE pcl_common pcl_features pcl_search pcl_kdtree)
  target_compile_definitions(scrubplan-accuracy PRIVATE SCRUBPLAN_BENCH_HAVE_PCL=1)
endif()

# Kinematics (issue 4): bench_kinematics times the RM-65 closed form, the generic chain and DLS;
# KDL (optional, Debian liborocos-kdl-dev) FK, Jacobian and ChainIkSolverPos_NR_JL beside them.
target_sources(scrubplan-bench PRIVATE bench_kinematics.cpp)
find_package(orocos_kdl QUIET)
if(orocos_kdl_FOUND)
  message(STATUS "scrubplan: KDL found; bench_kinematics times KDL beside scrubplan")
  find_library(SCRUBPLAN_KDL_LIBRARY NAMES ${orocos_kdl_LIBRARIES} orocos-kdl)
  target_include_directories(scrubplan-bench SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})
  target_link_libraries(scrubplan-bench PRIVATE ${SCRUBPLAN_KDL_LIBRARY})
  target_compile_definitions(scrubplan-bench PRIVATE SCRUBPLAN_BENCH_HAVE_KDL=1)
endif()

# Hand-eye calibration (issue 4 §6): bench_hand_eye.cpp, on the scene generator of the tests.
# OpenCV's calibrateHandEye is timed beside it when installed (optional, never in CI: Debian
# libopencv-calib3d-dev is enough; its CMake config comes with libopencv-dev, otherwise the
# headers and libraries are looked up directly).
target_sources(scrubplan-bench PRIVATE bench_hand_eye.cpp)
target_include_directories(scrubplan-bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
option(SCRUBPLAN_BENCH_OPENCV "Time OpenCV's calibrateHandEye beside scrubplan when found" ON)
if(SCRUBPLAN_BENCH_OPENCV)
  find_package(OpenCV QUIET COMPONENTS core calib3d)
  if(OpenCV_FOUND)
    target_link_libraries(scrubplan-bench PRIVATE opencv_core opencv_calib3d)
    target_compile_definitions(scrubplan-bench PRIVATE SCRUBPLAN_BENCH_HAVE_OPENCV=1)
    message(STATUS "scrubplan: OpenCV ${OpenCV_VERSION} found; the hand-eye bench times it")
  else()
    find_path(SCRUBPLAN_OPENCV_INCLUDE_DIR opencv2/calib3d.hpp PATH_SUFFIXES opencv4)
    find_library(SCRUBPLAN_OPENCV_CORE_LIBRARY opencv_core)
    find_library(SCRUBPLAN_OPENCV_CALIB3D_LIBRARY opencv_calib3d)
    if(SCRUBPLAN_OPENCV_INCLUDE_DIR AND SCRUBPLAN_OPENCV_CORE_LIBRARY
        AND SCRUBPLAN_OPENCV_CALIB3D_LIBRARY)
      target_include_directories(scrubplan-bench SYSTEM PRIVATE ${SCRUBPLAN_OPENCV_INCLUDE_DIR})
      target_link_libraries(scrubplan-bench PRIVATE ${SCRUBPLAN_OPENCV_CALIB3D_LIBRARY}
        ${SCRUBPLAN_OPENCV_CORE_LIBRARY})
      target_compile_definitions(scrubplan-bench PRIVATE SCRUBPLAN_BENCH_HAVE_OPENCV=1)
      message(STATUS "scrubplan: OpenCV calib3d found (${SCRUBPLAN_OPENCV_CALIB3D_LIBRARY}); "
        "the hand-eye bench times it")
    endif()
  endif()
endif()
if(SCRUBPLAN_BUILD_TESTS)
  add_test(NAME bench.smoke.hand_eye COMMAND scrubplan-bench
    "--benchmark_filter=BM_HandEye/(park|refine)/10$" --benchmark_min_time=0.01)
  set_tests_properties(bench.smoke.hand_eye PROPERTIES LABELS bench)
endif()

# Streaming (issue 5 §6): bench_streaming.cpp times the setpoint FIFO beside Debian's
# moodycamel::ReaderWriterQueue (optional, header-only, libreaderwriterqueue-dev: without it the
# peer is skipped with a message), the time to the first command (segmented vs plan everything
# first) and the period jitter of a Stream over a null sink with a busy core.
target_sources(scrubplan-bench PRIVATE bench_streaming.cpp)
find_package(Threads REQUIRED)
target_link_libraries(scrubplan-bench PRIVATE Threads::Threads)
find_path(SCRUBPLAN_READERWRITERQUEUE_INCLUDE_DIR readerwriterqueue/readerwriterqueue.h)
if(SCRUBPLAN_READERWRITERQUEUE_INCLUDE_DIR)
  message(STATUS "scrubplan: moodycamel::ReaderWriterQueue found; the queue bench times it")
  target_include_directories(scrubplan-bench SYSTEM PRIVATE ${SCRUBPLAN_READERWRITERQUEUE_INCLUDE_DIR})
  target_compile_definitions(scrubplan-bench PRIVATE SCRUBPLAN_BENCH_HAVE_READERWRITERQUEUE=1)
endif()
