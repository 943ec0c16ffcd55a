# libFuzzer targets (issue 21 §4): one per reader and decoder, built by the `fuzz` preset
# (clang++-14, the libraries with -fsanitize=fuzzer-no-link,address,undefined) and run by
# scripts/fuzz.sh. The seed corpora are generated into ${CMAKE_CURRENT_BINARY_DIR}/seeds by
# make_seeds from the real files in data/; fuzz/corpus/ holds a few hand-written protocol seeds.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "SCRUBPLAN_BUILD_FUZZ needs clang (libFuzzer): use the `fuzz` preset")
endif()

set(_sp_fuzz_io pcd ply obj png tiff intrinsics urdf pose_json hand_eye_json trajectory_csv
  setpoint_csv points_csv spline_json)
set(_sp_fuzz_robot exec_log decode framing sim realtime_push)
set(SCRUBPLAN_FUZZ_TARGETS)
foreach(_t IN LISTS _sp_fuzz_io _sp_fuzz_robot)
  add_executable(fuzz_${_t} fuzz_${_t}.cpp)
  target_link_options(fuzz_${_t} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${_t} PRIVATE scrubplan_warnings)
  if(_t IN_LIST _sp_fuzz_io)
    target_link_libraries(fuzz_${_t} PRIVATE scrubplan::io)
  else()
    target_link_libraries(fuzz_${_t} PRIVATE scrubplan::robot)
  endif()
  list(APPEND SCRUBPLAN_FUZZ_TARGETS fuzz_${_t})
endforeach()

add_executable(make_seeds make_seeds.cpp)
target_link_libraries(make_seeds PRIVATE scrubplan::io scrubplan::robot scrubplan_warnings)
set(_sp_seeds_stamp ${CMAKE_CURRENT_BINARY_DIR}/seeds.stamp)
add_custom_command(OUTPUT ${_sp_seeds_stamp}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_CURRENT_BINARY_DIR}/seeds
  COMMAND make_seeds ${PROJECT_SOURCE_DIR}/data ${CMAKE_CURRENT_BINARY_DIR}/seeds
  COMMAND ${CMAKE_COMMAND} -E touch ${_sp_seeds_stamp}
  DEPENDS make_seeds
  COMMENT "fuzz: seed corpora from data/ into ${CMAKE_CURRENT_BINARY_DIR}/seeds")
add_custom_target(fuzz_seeds ALL DEPENDS ${_sp_seeds_stamp})
