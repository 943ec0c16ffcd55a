find_package(Catch2 2 REQUIRED)
include(Catch)

add_library(scrubplan_test_main OBJECT main.cpp)
target_link_libraries(scrubplan_test_main PUBLIC Catch2::Catch2)

# Test executables that run threads (client and simulator over sockets, streaming). Their tests
# get the label `threads` beside `unit`, and the target scrubplan_threaded_tests builds whichever
# of them are added (a name not added yet costs nothing): the tsan preset builds only that target
# and runs only that label.
set(SCRUBPLAN_THREADED_TESTS test_robot_client test_controller_info test_rm65_sim test_rm65_sim_sdk
  test_realtime_push test_streaming)
add_custom_target(scrubplan_threaded_tests)

# One test executable per public header (STYLE.md §12).
function(scrubplan_add_test name)
  add_executable(${name} ${name}.cpp)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE scrubplan_test_main scrubplan::core scrubplan_warnings
    ${ARGN})
  # --warn NoTests: a discovered name that matches no test case fails instead of passing empty
  # (Catch's discovery cuts a name at ';', a CMake list separator: such pieces match nothing).
  catch_discover_tests(${name} EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)
  if(name IN_LIST SCRUBPLAN_THREADED_TESTS)
    # Catch's discovery splits a list-valued property, so the second label is set by a script
    # that ctest reads after the discovered tests (${name}_TESTS lists them).
    set(_labels ${CMAKE_CURRENT_BINARY_DIR}/${name}_threads_label.cmake)
    file(WRITE ${_labels} "if(DEFINED ${name}_TESTS)\n"
      "  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"unit;threads\")\nendif()\n")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${_labels})
    add_dependencies(scrubplan_threaded_tests ${name})
  endif()
endfunction()

scrubplan_add_test(test_bspline)
scrubplan_add_test(test_gauss_legendre)
scrubplan_add_test(test_atan2)
scrubplan_add_test(test_error)
scrubplan_add_test(test_normals)
scrubplan_add_test(test_region scrubplan::io)
target_compile_definitions(test_region PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
scrubplan_add_test(test_scan_lines)
scrubplan_add_test(test_cloud)
scrubplan_add_test(test_camera)
scrubplan_add_test(test_mesh)

# SciPy reference for the interpolation (Debian python3-scipy). Prefer Debian's interpreter: a
# python3 earlier on PATH (pyenv, venv) may lack SciPy.
find_package(nlohmann_json 3 REQUIRED)
set(SCRUBPLAN_SCIPY_PYTHON "" CACHE FILEPATH "Python interpreter with SciPy for the reference tests")
if(NOT SCRUBPLAN_SCIPY_PYTHON)
  find_program(_sp_py_debian python3 PATHS /usr/bin NO_DEFAULT_PATH)
  find_program(_sp_py_path python3)
  foreach(_sp_py IN ITEMS ${_sp_py_debian} ${_sp_py_path})
    execute_process(COMMAND ${_sp_py} -c "import scipy.interpolate"
      RESULT_VARIABLE _sp_rc OUTPUT_QUIET ERROR_QUIET)
    if(_sp_rc EQUAL 0)
      set(SCRUBPLAN_SCIPY_PYTHON ${_sp_py} CACHE FILEPATH "" FORCE)
      break()
    endif()
  endforeach()
endif()
scrubplan_add_test(test_interpolation nlohmann_json::nlohmann_json)
target_compile_definitions(test_interpolation PRIVATE
  SCRUBPLAN_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}"
  SCRUBPLAN_SCIPY_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/scipy_interp.py")
if(SCRUBPLAN_SCIPY_PYTHON)
  message(STATUS "scrubplan: SciPy reference tests with ${SCRUBPLAN_SCIPY_PYTHON}")
  target_compile_definitions(test_interpolation PRIVATE
    SCRUBPLAN_SCIPY_PYTHON="${SCRUBPLAN_SCIPY_PYTHON}")
else()
  message(WARNING "scrubplan: no python3 with SciPy found; the SciPy comparison test will fail")
endif()
scrubplan_add_test(test_arc_length)
scrubplan_add_test(test_stress)
scrubplan_add_test(test_io_csv scrubplan::io)
scrubplan_add_test(test_io_spline_json scrubplan::io nlohmann_json::nlohmann_json)
scrubplan_add_test(test_io_pose_json scrubplan::io)
scrubplan_add_test(test_virtual_camera)
target_compile_definitions(test_virtual_camera PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
scrubplan_add_test(test_depth_noise)
foreach(_t test_io_csv test_io_spline_json)
  target_compile_definitions(${_t} PRIVATE SCRUBPLAN_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}")
endforeach()

# ---- the scrubplan-curve app: the real scan line, and bad input (exit 2, one line) ----------
# An app run checked by tests/app/expect.cmake: exit code, stdout/stderr regexes, files.
function(scrubplan_expect_test app name rc)
  add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:${app}> -DEXPECT_RC=${rc}
    ${ARGN} -P ${CMAKE_CURRENT_SOURCE_DIR}/app/expect.cmake)
  set_tests_properties(${name} PROPERTIES LABELS app)
endfunction()

if(TARGET scrubplan-curve)
  set(_app_dir ${CMAKE_CURRENT_BINARY_DIR}/app)
  file(MAKE_DIRECTORY ${_app_dir})
  file(WRITE ${_app_dir}/bad_header.csv "a,b,c\n1,2,3\n")
  file(WRITE ${_app_dir}/nan.csv "x,y,z\n0,0,0.7\n0.002,nan,0.7\n0.004,0,0.7\n")
  file(WRITE ${_app_dir}/too_few.csv "x,y,z\n0.1,0.2,0.7\n")
  file(WRITE ${_app_dir}/dups.csv "x,y,z\n0.1,0.2,0.7\n0.1,0.2,0.7\n0.1,0.2,0.7\n0.1,0.2,0.7\n")
  file(WRITE ${_app_dir}/truncated.csv "x,y,z\n0.1,0.2,0.7\n0.2,0.2")
  function(scrubplan_app_test name rc)
    scrubplan_expect_test(scrubplan-curve ${name} ${rc} ${ARGN})
  endfunction()
  set(_real ${PROJECT_SOURCE_DIR}/data/five_people_row.csv)
  scrubplan_app_test(app.curve.real_scan_line 0
    "-DARGS=--in|${_real}|--step|0.002|--out|${_app_dir}/real.csv|--spline-json|${_app_dir}/real.json"
    "-DEXPECT_STDOUT=88 read.*step fluctuation  max [0-9.e-]+, mean.*max deviation"
    -DEXPECT_FILE=${_app_dir}/real.csv "-DEXPECT_FILE_HEAD=^s,u,x,y,z,tx,ty,tz\n0,0,")
  foreach(_st first-order second-order corrected)
    scrubplan_app_test(app.curve.stepper.${_st} 0
      "-DARGS=--in|${_real}|--stepper|${_st}|--param|centripetal|--out|${_app_dir}/${_st}.csv"
      "-DEXPECT_STDOUT=\\(${_st}\\)")
  endforeach()
  scrubplan_app_test(app.curve.help 0 "-DARGS=--help" "-DEXPECT_STDOUT=metres")
  scrubplan_app_test(app.curve.missing_file 2
    "-DARGS=--in|${_app_dir}/nope.csv|--out|${_app_dir}/o1.csv" "-DEXPECT_STDERR=nope.csv: cannot open"
    -DEXPECT_NO_FILE=${_app_dir}/o1.csv)
  scrubplan_app_test(app.curve.bad_header 2
    "-DARGS=--in|${_app_dir}/bad_header.csv|--out|${_app_dir}/o2.csv" "-DEXPECT_STDERR=header 'x,y,z'"
    -DEXPECT_NO_FILE=${_app_dir}/o2.csv)
  scrubplan_app_test(app.curve.nan 2
    "-DARGS=--in|${_app_dir}/nan.csv|--out|${_app_dir}/o3.csv" "-DEXPECT_STDERR=nan.csv:3: non-finite"
    -DEXPECT_NO_FILE=${_app_dir}/o3.csv)
  scrubplan_app_test(app.curve.too_few 2
    "-DARGS=--in|${_app_dir}/too_few.csv|--out|${_app_dir}/o4.csv" "-DEXPECT_STDERR=at least 2 distinct points, got 1"
    -DEXPECT_NO_FILE=${_app_dir}/o4.csv)
  scrubplan_app_test(app.curve.duplicates_only 2
    "-DARGS=--in|${_app_dir}/dups.csv|--out|${_app_dir}/o5.csv" "-DEXPECT_STDERR=3 duplicate\\(s\\) merged"
    -DEXPECT_NO_FILE=${_app_dir}/o5.csv)
  scrubplan_app_test(app.curve.duplicates_strict 2
    "-DARGS=--in|${_app_dir}/dups.csv|--strict|--out|${_app_dir}/o6.csv" "-DEXPECT_STDERR=duplicate point"
    -DEXPECT_NO_FILE=${_app_dir}/o6.csv)
  scrubplan_app_test(app.curve.truncated 2
    "-DARGS=--in|${_app_dir}/truncated.csv|--out|${_app_dir}/o7.csv" "-DEXPECT_STDERR=truncated.csv:3: expected 3 values"
    -DEXPECT_NO_FILE=${_app_dir}/o7.csv)
  scrubplan_app_test(app.curve.bad_step 2
    "-DARGS=--in|${_real}|--step|-1|--out|${_app_dir}/o8.csv" "-DEXPECT_STDERR=step"
    -DEXPECT_NO_FILE=${_app_dir}/o8.csv)
  scrubplan_app_test(app.curve.bad_stepper 2
    "-DARGS=--in|${_real}|--stepper|magic|--out|${_app_dir}/o9.csv" "-DEXPECT_STDERR=stepper"
    -DEXPECT_NO_FILE=${_app_dir}/o9.csv)
  scrubplan_app_test(app.curve.unwritable 2
    "-DARGS=--in|${_real}|--out|${_app_dir}/no/such/dir/o.csv" "-DEXPECT_STDERR=cannot open for writing")
  # Bounds (issue 21 §3): the step, and the samples from length / step before sampling; short
  # messages (no 309-digit DBL_MAX).
  foreach(_st 1e-9 1e-7 0 nan)
    scrubplan_app_test(app.curve.step_${_st} 2
      "-DARGS=--in|${_real}|--step|${_st}|--out|${_app_dir}/s_${_st}.csv"
      "-DEXPECT_STDERR=^scrubplan-curve: error: --step: [^\n]*(is outside \\[1e-05, 1\\]|is not a finite number)\n$"
      -DEXPECT_NO_FILE=${_app_dir}/s_${_st}.csv)
  endforeach()
  file(WRITE ${_app_dir}/long.csv "x,y,z\n0,0,0.7\n50000,1,0.7\n100000,0,0.7\n")
  scrubplan_app_test(app.curve.too_many_samples 2
    "-DARGS=--in|${_app_dir}/long.csv|--step|1e-5|--out|${_app_dir}/s_long.csv"
    "-DEXPECT_STDERR=long.csv: --step 1e-05 m on the 100000 m curve would take 1e\\+10 samples \\(at most 2000000\\)"
    -DEXPECT_NO_FILE=${_app_dir}/s_long.csv)
  scrubplan_app_test(app.curve.directory 2
    "-DARGS=--in|${_app_dir}|--out|${_app_dir}/s_dir.csv" "-DEXPECT_STDERR=app: is a directory, not a file"
    -DEXPECT_NO_FILE=${_app_dir}/s_dir.csv)
  # Out of memory is exit 2 with one line: 2·10⁶ samples of a 19 m curve (the 300 MB CSV) in a
  # 400 MB address space (prlimit, util-linux; not under a sanitizer, whose shadow needs more).
  find_program(SCRUBPLAN_PRLIMIT prlimit)
  if(SCRUBPLAN_PRLIMIT AND NOT CMAKE_CXX_FLAGS MATCHES "sanitize")
    file(WRITE ${_app_dir}/long19.csv "x,y,z\n0,0,0.7\n10,1,0.7\n19,0,0.7\n")
    add_test(NAME app.curve.out_of_memory COMMAND ${CMAKE_COMMAND} -DAPP=${SCRUBPLAN_PRLIMIT}
      -DEXPECT_RC=2 "-DARGS=--as=400000000|$<TARGET_FILE:scrubplan-curve>|--in|${_app_dir}/long19.csv|--step|1e-5|--out|${_app_dir}/oom.csv"
      "-DEXPECT_STDERR=^scrubplan-curve: error: out of memory\n$" -DEXPECT_NO_FILE=${_app_dir}/oom.csv
      -P ${CMAKE_CURRENT_SOURCE_DIR}/app/expect.cmake)
    set_tests_properties(app.curve.out_of_memory PROPERTIES LABELS app)
  endif()
  # Writers (issue 21 §2): '-' is stdout (the summary to stderr); a failed write says so, exit 2.
  scrubplan_app_test(app.curve.stdout 0 "-DARGS=--in|${_real}|--out|-"
    "-DEXPECT_STDOUT=^s,u,x,y,z,tx,ty,tz\n0,0,[^\n]*\n[0-9]" "-DEXPECT_STDOUT_NOT=wrote|scrubplan-curve")
  if(EXISTS /dev/full)
    scrubplan_app_test(app.curve.dev_full 2 "-DARGS=--in|${_real}|--out|/dev/full"
      "-DEXPECT_STDERR=/dev/full: write failed \\(No space left on device\\); not written"
      "-DEXPECT_STDOUT_NOT=wrote")
  endif()
  scrubplan_app_test(app.curve.json_unwritable 2
    "-DARGS=--in|${_real}|--out|${_app_dir}/kept_first.csv|--spline-json|${_app_dir}/no/such/dir/o.json"
    "-DEXPECT_STDERR=o.json: cannot open for writing.*not written \\([^)]*kept_first.csv was written\\)"
    "-DEXPECT_STDOUT_NOT=wrote")
endif()

# ---- consumer tests: find_package against a staged install, and add_subdirectory ---------------
set(_staged ${CMAKE_CURRENT_BINARY_DIR}/staged)
add_test(NAME consumer.install
  COMMAND ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --prefix ${_staged})
set_tests_properties(consumer.install PROPERTIES FIXTURES_SETUP scrubplan_staged LABELS consumer)
add_test(NAME consumer.find_package
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test ${CMAKE_CURRENT_SOURCE_DIR}/consumer
    ${CMAKE_CURRENT_BINARY_DIR}/consumer_find_package
    --build-generator ${CMAKE_GENERATOR}
    --build-options -DCONSUMER_MODE=find_package -DCMAKE_PREFIX_PATH=${_staged}
      -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
    --test-command consumer)
set_tests_properties(consumer.find_package PROPERTIES FIXTURES_REQUIRED scrubplan_staged
  LABELS consumer)
add_test(NAME consumer.add_subdirectory
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test ${CMAKE_CURRENT_SOURCE_DIR}/consumer
    ${CMAKE_CURRENT_BINARY_DIR}/consumer_add_subdirectory
    --build-generator ${CMAKE_GENERATOR}
    --build-options -DCONSUMER_MODE=add_subdirectory -DSCRUBPLAN_SOURCE_DIR=${PROJECT_SOURCE_DIR}
      -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
    --test-command consumer)
set_tests_properties(consumer.add_subdirectory PROPERTIES LABELS consumer)

# ---- formatting gate: any clang-format diff fails the suite ------------------------------------
find_program(SCRUBPLAN_CLANG_FORMAT NAMES clang-format clang-format-14)
if(SCRUBPLAN_CLANG_FORMAT)
  add_test(NAME format.clang_format COMMAND ${CMAKE_COMMAND}
    -DCLANG_FORMAT=${SCRUBPLAN_CLANG_FORMAT} -DROOT=${PROJECT_SOURCE_DIR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_format.cmake)
  set_tests_properties(format.clang_format PROPERTIES LABELS format)
else()
  message(WARNING "scrubplan: clang-format not found; the formatting gate is not registered")
endif()
# ---- structure gate: no function over 150 lines in include/, src/, apps/ (pmccabe) -------------
# tests/check_structure.py also measures the apps' line budget and detail:: outside the library
# (`python3 tests/check_structure.py apps|detail .`), not gated yet (issue 23).
find_program(SCRUBPLAN_PMCCABE NAMES pmccabe)
find_package(Python3 COMPONENTS Interpreter)
if(SCRUBPLAN_PMCCABE AND Python3_Interpreter_FOUND)
  add_test(NAME format.function_length COMMAND Python3::Interpreter
    ${CMAKE_CURRENT_SOURCE_DIR}/check_structure.py functions ${PROJECT_SOURCE_DIR})
  set_tests_properties(format.function_length PROPERTIES LABELS format)
else()
  message(WARNING "scrubplan: pmccabe not found; the function-length gate is not registered")
endif()
scrubplan_add_test(test_io_depth_image scrubplan::io TIFF::TIFF ZLIB::ZLIB)
scrubplan_add_test(test_io_intrinsics scrubplan::io)
scrubplan_add_test(test_io_obj scrubplan::io)
scrubplan_add_test(test_io_pcd scrubplan::io liblzf::liblzf)
scrubplan_add_test(test_io_ply scrubplan::io)
foreach(_t test_io_depth_image test_io_intrinsics test_io_obj test_io_pcd test_io_ply)
  target_compile_definitions(${_t} PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
    SCRUBPLAN_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}")
endforeach()
scrubplan_add_test(test_pose)
scrubplan_add_test(test_plan)
scrubplan_add_test(test_io_trajectory scrubplan::io nlohmann_json::nlohmann_json)
scrubplan_add_test(test_tool_frame)
scrubplan_add_test(test_timing)
scrubplan_add_test(test_clearance scrubplan::io)
target_compile_definitions(test_clearance PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
scrubplan_add_test(test_realtime_memory)
scrubplan_add_test(test_arm)
scrubplan_add_test(test_subdivision scrubplan::io)
target_compile_definitions(test_subdivision PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
scrubplan_add_test(test_accuracy scrubplan::io)
target_compile_definitions(test_accuracy PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

# ---- the scrubplan-plan app: the default scene, real clouds and depth, bad input -------------

if(TARGET scrubplan-plan)
  set(_plan_dir ${CMAKE_CURRENT_BINARY_DIR}/app_plan)
  file(MAKE_DIRECTORY ${_plan_dir})
  file(WRITE ${_plan_dir}/bad_pose.json "{\"base_T_camera\": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}\n")
  file(WRITE ${_plan_dir}/truncated.pcd "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\nHEIGHT 2\nPOINTS 8\nDATA binary\nabc")
  function(scrubplan_plan_test name rc)
    scrubplan_expect_test(scrubplan-plan ${name} ${rc} ${ARGN})
  endfunction()
  set(_d ${PROJECT_SOURCE_DIR}/data/pcl_kinect)
  scrubplan_plan_test(app.plan.default_scene 0
    "-DARGS=--out|${_plan_dir}/default.csv|--json|${_plan_dir}/default.json|--ply|${_plan_dir}/default.ply"
    # smooth is the default (the *), its axis within 2° mean, 6° max of the mesh's normals.
    "-DEXPECT_STDOUT=20 kept.*vs the mesh: mean.*smooth \\*[^\n]*vs true normal mean 1\\.[0-9]+, max [1-5]\\.[0-9]+ deg.*plan total"
    -DEXPECT_FILE=${_plan_dir}/default.csv
    "-DEXPECT_FILE_HEAD=^line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz\n0,0,0,")
  # The real Kinect cloud: the nearest person's back (1.8 m, right of the image), automatic
  # region within a camera-frame box around that person.
  scrubplan_plan_test(app.plan.five_people 0
    "-DARGS=--cloud|${_d}/five_people.pcd|--auto-region|--box-camera|0.3,-0.6,1.5,0.9,0.4,2.2|--lines|15|--out|${_plan_dir}/five.csv"
    "-DEXPECT_STDOUT=1[0-5] kept, [0-9]+ dropped.*vs estimated normal")
  scrubplan_plan_test(app.plan.five_people_roi_dense 0
    "-DARGS=--cloud|${_d}/five_people.pcd|--roi|470,150,600,330|--normals|dense|--orientation|smooth|--out|${_plan_dir}/five_roi.csv"
    "-DEXPECT_STDOUT=20 kept.*dense-dual-triangulation, [0-9]+ without")
  scrubplan_plan_test(app.plan.depth_tiff 0
    "-DARGS=--depth|${_d}/frame_20121214T142256.332395_depth.tiff|--intrinsics|${_d}/frame_20121214T142256.332395.xml|--roi|200,200,440,400|--lines|10|--out|${_plan_dir}/tiff.csv"
    "-DEXPECT_STDOUT=planned from the 16-bit depth image itself.*10 kept")
  # The same frame on the RM-65-B without a placement (the base is the camera): a travel passes
  # by the J1 axis, where the joint speeds hold the tool almost still — a clear failure, not a
  # motion of unbounded length (which once ran out of memory).
  scrubplan_plan_test(app.plan.depth_tiff_robot_too_long 3
    # ±10 samples of smoothing (the default before issue 23) make this frame's motion too long
    # (> 1 h); the default ±2 plans it in 303 s (app.run.dry_run_depth's baseline).
    "-DARGS=--depth|${_d}/frame_20121214T142256.332395_depth.tiff|--intrinsics|${_d}/frame_20121214T142256.332395.xml|--robot|rm65-b|--smooth-window|10|--out|${_plan_dir}/tiff_robot.csv"
    "-DEXPECT_STDERR=unreachable: RM65-B: the motion would take [0-9.e+]+ s \\(more than max_duration")
  scrubplan_plan_test(app.plan.help 0 "-DARGS=--help" "-DEXPECT_STDOUT=metres")
  scrubplan_plan_test(app.plan.missing_cloud 2
    "-DARGS=--cloud|${_plan_dir}/nope.pcd|--out|${_plan_dir}/x1.csv" "-DEXPECT_STDERR=nope.pcd"
    -DEXPECT_NO_FILE=${_plan_dir}/x1.csv)
  scrubplan_plan_test(app.plan.truncated_pcd 2
    "-DARGS=--cloud|${_plan_dir}/truncated.pcd|--out|${_plan_dir}/x2.csv" "-DEXPECT_STDERR=truncated.pcd"
    -DEXPECT_NO_FILE=${_plan_dir}/x2.csv)
  scrubplan_plan_test(app.plan.depth_without_intrinsics 2
    "-DARGS=--depth|${_d}/frame_20121214T142256.332395_depth.tiff|--out|${_plan_dir}/x3.csv"
    "-DEXPECT_STDERR=needs --intrinsics" -DEXPECT_NO_FILE=${_plan_dir}/x3.csv)
  scrubplan_plan_test(app.plan.bad_roi 2
    "-DARGS=--roi|10,10,5,20|--out|${_plan_dir}/x4.csv" "-DEXPECT_STDERR=--roi"
    -DEXPECT_NO_FILE=${_plan_dir}/x4.csv)
  scrubplan_plan_test(app.plan.empty_roi 2
    "-DARGS=--roi|0,0,4,4|--out|${_plan_dir}/x5.csv" "-DEXPECT_STDERR=no valid point"
    -DEXPECT_NO_FILE=${_plan_dir}/x5.csv)
  scrubplan_plan_test(app.plan.bad_base_T_camera 2
    "-DARGS=--base-T-camera|${_plan_dir}/bad_pose.json|--out|${_plan_dir}/x6.csv"
    "-DEXPECT_STDERR=not a rotation" -DEXPECT_NO_FILE=${_plan_dir}/x6.csv)
  scrubplan_plan_test(app.plan.press_depth_out_of_range 2
    "-DARGS=--press-depth|0.02|--out|${_plan_dir}/x7.csv" "-DEXPECT_STDERR=press-depth"
    -DEXPECT_NO_FILE=${_plan_dir}/x7.csv)
  scrubplan_plan_test(app.plan.mesh_without_pose 2
    "-DARGS=--mesh|${PROJECT_SOURCE_DIR}/data/makehuman/base.obj|--out|${_plan_dir}/x8.csv"
    "-DEXPECT_STDERR=--camera-pose" -DEXPECT_NO_FILE=${_plan_dir}/x8.csv)
  scrubplan_plan_test(app.plan.mesh_pose 0
    "-DARGS=--mesh|${PROJECT_SOURCE_DIR}/data/makehuman/base.obj|--mesh-scale|0.1|--mesh-group|body|--camera-pose|0,0.4,-0.8,0,0,3.14159265358979|--noise|none|--box-camera|-0.15,-0.1,0.5,0.15,0.3,1.2|--out|${_plan_dir}/mesh.csv"
    "-DEXPECT_STDOUT=(19|20) kept")
  # Joints (issue 4 §5): the default scene on the RM-65-B, setpoints at 20 ms; the robot with
  # the camera 1 m beyond the base along its z: the back 1.7 m away, unreachable, exit 3, no file.
  file(WRITE ${_plan_dir}/far_pose.json "{\"base_T_camera\": [[1,0,0,0],[0,1,0,0],[0,0,1,1],[0,0,0,1]]}\n")
  scrubplan_plan_test(app.plan.robot_rm65b 0
    "-DARGS=--robot|rm65-b|--period-ms|20|--lines|8|--out|${_plan_dir}/joints.csv"
    "-DEXPECT_STDOUT=[78] kept.*robot +RM65-B \\(default placement.*setpoints +[0-9]+ at 20 ms.*max speed [0-9.]+%, max acceleration [0-9.]+%.*press 5..5 mm"
    -DEXPECT_FILE=${_plan_dir}/joints.csv
    "-DEXPECT_FILE_HEAD=^line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz,t,phase,press,q1,q2,q3,q4,q5,q6\n0,0,0,[-0-9.e,]*,0,approach,-0.03,")
  # The same arm as a URDF chain (DLS IK): the whole default scene, every line (issue 4: it
  # used to lose the path at line 1, sample 44).
  scrubplan_plan_test(app.plan.robot_urdf 0
    "-DARGS=--robot|${PROJECT_SOURCE_DIR}/data/rm65/RM65-B.urdf|--period-ms|20|--out|${_plan_dir}/joints_urdf.csv"
    "-DEXPECT_STDOUT=20 kept.*robot +RM65-B \\([^)]*RM65-B.urdf\\) \\(default placement.*setpoints +[0-9]+ at 20 ms.*max speed [0-9.]+%, max acceleration [0-9.]+%.*press 5..5 mm"
    -DEXPECT_FILE=${_plan_dir}/joints_urdf.csv
    "-DEXPECT_FILE_HEAD=^line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz,t,phase,press,q1,q2,q3,q4,q5,q6\n0,0,0,[-0-9.e,]*,0,approach,-0.03,")
  scrubplan_plan_test(app.plan.robot_unreachable 3
    "-DARGS=--robot|rm65-b|--lines|6|--base-T-camera|${_plan_dir}/far_pose.json|--out|${_plan_dir}/x_unreach.csv"
    "-DEXPECT_STDERR=unreachable: RM65-B: no line within the arm's reach: every sample of 6 lines trimmed"
    -DEXPECT_NO_FILE=${_plan_dir}/x_unreach.csv)
  # Bounds (issue 21 §3): --step, --lines, the samples of all the lines, placements; options a
  # source does not use; intrinsics of another size than an organized cloud; short messages.
  foreach(_st 1e-9 0)
    scrubplan_plan_test(app.plan.step_${_st} 2 "-DARGS=--step|${_st}|--out|${_plan_dir}/b_${_st}.csv"
      "-DEXPECT_STDERR=^scrubplan-plan: error: --step: ${_st} is outside \\[1e-05, 1\\]\n$"
      -DEXPECT_NO_FILE=${_plan_dir}/b_${_st}.csv)
  endforeach()
  foreach(_n 4294967296 0 auto)
    scrubplan_plan_test(app.plan.lines_${_n} 2 "-DARGS=--lines|${_n}|--out|${_plan_dir}/l_${_n}.csv"
      "-DEXPECT_STDERR=^scrubplan-plan: error: --lines: Value [^\n]* not in range 1 to 10000\n$"
      -DEXPECT_NO_FILE=${_plan_dir}/l_${_n}.csv)
  endforeach()
  scrubplan_plan_test(app.plan.too_many_samples 2
    "-DARGS=--step|1e-5|--lines|200|--out|${_plan_dir}/many.csv"
    "-DEXPECT_STDERR=too many samples: [0-9]+ on [0-9]+ line\\(s\\) and about [0-9]+ on the next at step 1e-05 m pass the maximum of 2000000"
    -DEXPECT_NO_FILE=${_plan_dir}/many.csv)
  scrubplan_plan_test(app.plan.camera_pose_default_scene 2
    "-DARGS=--camera-pose|0,0,0,0,0,0|--out|${_plan_dir}/n1.csv"
    "-DEXPECT_STDERR=--camera-pose does not apply to the default scene" -DEXPECT_NO_FILE=${_plan_dir}/n1.csv)
  foreach(_opt noise|none seed|3 subdivide|1 mesh-scale|0.1 distance|0.8 camera-pose|0,0,0,0,0,0)
    string(REGEX REPLACE "\\|.*" "" _name "${_opt}")
    scrubplan_plan_test(app.plan.${_name}_with_cloud 2
      "-DARGS=--cloud|${_d}/five_people.pcd|--${_opt}|--out|${_plan_dir}/n_${_name}.csv"
      "-DEXPECT_STDERR=--${_name} does not apply to --cloud" -DEXPECT_NO_FILE=${_plan_dir}/n_${_name}.csv)
  endforeach()
  scrubplan_plan_test(app.plan.inset_with_roi 2
    "-DARGS=--roi|200,200,400,300|--inset|2|--out|${_plan_dir}/n_inset.csv"
    "-DEXPECT_STDERR=--inset does not apply to --roi" -DEXPECT_NO_FILE=${_plan_dir}/n_inset.csv)
  scrubplan_plan_test(app.plan.max_incidence_with_box 2
    "-DARGS=--box-camera|-0.2,-0.3,0.5,0.2,0.3,1.0|--max-incidence|50|--out|${_plan_dir}/n_mi.csv"
    "-DEXPECT_STDERR=--max-incidence does not apply to a box without --auto-region" -DEXPECT_NO_FILE=${_plan_dir}/n_mi.csv)
  scrubplan_plan_test(app.plan.smooth_window_with_deviation 2
    "-DARGS=--orientation|deviation|--smooth-window|5|--out|${_plan_dir}/n_sw.csv"
    "-DEXPECT_STDERR=--smooth-window does not apply to --orientation deviation" -DEXPECT_NO_FILE=${_plan_dir}/n_sw.csv)
  scrubplan_plan_test(app.plan.contour_threshold_with_smooth 2
    "-DARGS=--orientation|smooth|--contour-threshold|3|--out|${_plan_dir}/n_ct.csv"
    "-DEXPECT_STDERR=--contour-threshold does not apply to --orientation smooth" -DEXPECT_NO_FILE=${_plan_dir}/n_ct.csv)
  scrubplan_plan_test(app.plan.speed_without_robot 2 "-DARGS=--speed|0.1|--out|${_plan_dir}/n_speed.csv"
    "-DEXPECT_STDERR=--speed needs --robot" -DEXPECT_NO_FILE=${_plan_dir}/n_speed.csv)
  scrubplan_plan_test(app.plan.noise_with_depth 2
    "-DARGS=--depth|${_d}/frame_20121214T142256.332395_depth.tiff|--intrinsics|${_d}/frame_20121214T142256.332395.xml|--noise|none|--out|${_plan_dir}/n_depth.csv"
    "-DEXPECT_STDERR=--noise does not apply to --depth" -DEXPECT_NO_FILE=${_plan_dir}/n_depth.csv)
  file(WRITE ${_plan_dir}/k100.json "{\"fx\": 525, \"fy\": 525, \"cx\": 49.5, \"cy\": 49.5, \"depth_scale\": 0.001, \"width\": 100, \"height\": 100}\n")
  scrubplan_plan_test(app.plan.cloud_intrinsics_mismatch 2
    "-DARGS=--cloud|${_d}/frame_20121214T142256.332395.pcd|--intrinsics|${_plan_dir}/k100.json|--out|${_plan_dir}/n_k.csv"
    "-DEXPECT_STDERR=intrinsics for 100 x 100 but the cloud is 640 x 480" -DEXPECT_NO_FILE=${_plan_dir}/n_k.csv)
  file(WRITE ${_plan_dir}/far_far_pose.json "{\"base_T_camera\": [[1,0,0,1e308],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}\n")
  scrubplan_plan_test(app.plan.absurd_placement 2
    "-DARGS=--robot|rm65-b|--base-T-camera|${_plan_dir}/far_far_pose.json|--out|${_plan_dir}/n_far.csv"
    "-DEXPECT_STDERR=far_far_pose.json: absurd placement: a translation of 1e\\+308 m \\(at most 100 m from the origin\\)"
    -DEXPECT_NO_FILE=${_plan_dir}/n_far.csv)
  scrubplan_plan_test(app.plan.absurd_camera_pose 2
    "-DARGS=--mesh|${PROJECT_SOURCE_DIR}/data/makehuman/base.obj|--camera-pose|1e300,0,0,0,0,0|--out|${_plan_dir}/n_cp.csv"
    "-DEXPECT_STDERR=--camera-pose: absurd placement: a translation of 1e\\+300 m" -DEXPECT_NO_FILE=${_plan_dir}/n_cp.csv)
  scrubplan_plan_test(app.plan.directory_cloud 2
    "-DARGS=--cloud|${_plan_dir}|--out|${_plan_dir}/n_dir.csv"
    "-DEXPECT_STDERR=app_plan: is a directory, not a file" -DEXPECT_NO_FILE=${_plan_dir}/n_dir.csv)
  # Writers: a failed write keeps the old file and never says "wrote".
  scrubplan_plan_test(app.plan.ply_unwritable 2
    "-DARGS=--lines|4|--out|${_plan_dir}/w_out.csv|--ply|${_plan_dir}/no/such/dir/o.ply"
    "-DEXPECT_STDERR=o.ply: cannot open for writing.*not written \\([^)]*w_out.csv was written\\)"
    "-DEXPECT_STDOUT_NOT=wrote")
  if(EXISTS /dev/full)
    scrubplan_plan_test(app.plan.dev_full 2 "-DARGS=--lines|4|--out|/dev/full"
      "-DEXPECT_STDERR=/dev/full: write failed \\(No space left on device\\); not written"
      "-DEXPECT_STDOUT_NOT=wrote")
  endif()
  scrubplan_plan_test(app.plan.robot_bad_urdf 2
    "-DARGS=--robot|${_plan_dir}/truncated.pcd|--out|${_plan_dir}/x_urdf.csv"
    "-DEXPECT_STDERR=truncated.pcd" -DEXPECT_NO_FILE=${_plan_dir}/x_urdf.csv)
endif()
scrubplan_add_test(test_kinematics)
scrubplan_add_test(test_rm65)
scrubplan_add_test(test_io_urdf scrubplan::io)
foreach(_t test_kinematics test_rm65 test_io_urdf)
  target_compile_definitions(${_t} PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
endforeach()
target_link_libraries(test_kinematics PRIVATE scrubplan::io)
target_link_libraries(test_rm65 PRIVATE scrubplan::io)
# ---- scrubplan::robot: codec, client against the in-process simulator, simulator model ------
scrubplan_add_test(test_robot_protocol scrubplan::robot nlohmann_json::nlohmann_json)
scrubplan_add_test(test_rm65_sim scrubplan::robot)
scrubplan_add_test(test_rm65_sim_sdk scrubplan::robot nlohmann_json::nlohmann_json)
scrubplan_add_test(test_realtime_push scrubplan::robot nlohmann_json::nlohmann_json)
target_compile_definitions(test_rm65_sim PRIVATE SCRUBPLAN_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}")
scrubplan_add_test(test_robot_client scrubplan::robot)
scrubplan_add_test(test_controller_info scrubplan::robot)
if(TARGET rm65-sim)
  set(_sim_dir ${CMAKE_CURRENT_BINARY_DIR}/app_sim)
  file(MAKE_DIRECTORY ${_sim_dir})
  function(scrubplan_sim_test name rc)
    scrubplan_expect_test(rm65-sim ${name} ${rc} ${ARGN})
  endfunction()
  scrubplan_sim_test(app.sim.help 0 "-DARGS=--help"
    "-DEXPECT_STDOUT=--generation.*--max-clients.*--split-replies.*Exit codes: 0 stopped.*1 cannot listen.*2 a bad option")
  scrubplan_sim_test(app.sim.ephemeral_port 0
    "-DARGS=--listen|127.0.0.1:0|--generation|2|--duration|0.2|--log|${_sim_dir}/exec.csv"
    "-DEXPECT_STDOUT=listening on 127.0.0.1:[1-9][0-9]* \\(generation 2, RM65-B\\).*0 messages"
    -DEXPECT_FILE=${_sim_dir}/exec.csv "-DEXPECT_FILE_HEAD=^t,mode,q1,q2,q3,q4,q5,q6,x,y,z,roll,pitch,yaw\n")
  scrubplan_sim_test(app.sim.bad_listen 2 "-DARGS=--listen|nowhere" "-DEXPECT_STDERR=expected HOST:PORT")
  scrubplan_sim_test(app.sim.home_outside_limits 2
    "-DARGS=--listen|127.0.0.1:0|--home|179,0,0,0,0,0" "-DEXPECT_STDERR=initial_q outside the joint limits")
  # Bad options: one line, exit 2, nothing bound (a validator that let one through would run
  # for --duration 0.1 and exit 0).
  scrubplan_sim_test(app.sim.duration_negative 2 "-DARGS=--listen|127.0.0.1:0|--duration|-1"
    "-DEXPECT_STDERR=^rm65-sim: --duration: expected a number in \\[0, 1e\\+06\\], got '-1'")
  scrubplan_sim_test(app.sim.duration_nan 2 "-DARGS=--listen|127.0.0.1:0|--duration|nan"
    "-DEXPECT_STDERR=--duration: expected a number in .*got 'nan'")
  scrubplan_sim_test(app.sim.hold_ms_inf 2 "-DARGS=--listen|127.0.0.1:0|--duration|0.1|--hold-ms|inf"
    "-DEXPECT_STDERR=--hold-ms: expected a number in \\[0, 3\\.6e\\+06\\], got 'inf'")
  scrubplan_sim_test(app.sim.tick_nan 2 "-DARGS=--listen|127.0.0.1:0|--duration|0.1|--tick-ms|nan"
    "-DEXPECT_STDERR=--tick-ms: expected a number in \\[0\\.1, 50\\], got 'nan'")
  scrubplan_sim_test(app.sim.count_negative 2 "-DARGS=--listen|127.0.0.1:0|--duration|0.1|--drop-after|-3"
    "-DEXPECT_STDERR=--drop-after: expected a whole number in \\[0, 1000000000000\\], got '-3'")
  scrubplan_sim_test(app.sim.max_clients_zero 2 "-DARGS=--listen|127.0.0.1:0|--duration|0.1|--max-clients|0"
    "-DEXPECT_STDERR=--max-clients: expected a whole number in \\[1, 64\\], got '0'")
  scrubplan_sim_test(app.sim.error_code_range 2 "-DARGS=--listen|127.0.0.1:0|--duration|0.1|--error-code|0x10000"
    "-DEXPECT_STDERR=--error-code: expected 1..0xFFFF")
  scrubplan_sim_test(app.sim.home_nan 2 "-DARGS=--listen|127.0.0.1:0|--duration|0.1|--home|nan,0,0,0,0,0"
    "-DEXPECT_STDERR=--home: expected a number in \\[-360, 360\\], got 'nan'")
  scrubplan_sim_test(app.sim.unknown_option 2 "-DARGS=--listen|127.0.0.1:0|--duration|0.1|--bogus"
    "-DEXPECT_STDERR=^rm65-sim: .*--bogus")
endif()
scrubplan_add_test(test_hand_eye)
scrubplan_add_test(test_io_hand_eye_json scrubplan::io nlohmann_json::nlohmann_json)
target_compile_definitions(test_io_hand_eye_json PRIVATE
  SCRUBPLAN_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}")

# ---- the scrubplan-handeye app: a round trip from a known X, and bad input -------------------
if(TARGET scrubplan-handeye)
  set(_he_dir ${CMAKE_CURRENT_BINARY_DIR}/app_handeye)
  file(MAKE_DIRECTORY ${_he_dir})
  add_executable(test_app_handeye app/test_app_handeye.cpp)
  target_include_directories(test_app_handeye PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(test_app_handeye PRIVATE scrubplan_test_main scrubplan::io
    scrubplan_warnings)
  target_compile_definitions(test_app_handeye PRIVATE SCRUBPLAN_APP_DIR="${_he_dir}"
    SCRUBPLAN_HANDEYE_APP="$<TARGET_FILE:scrubplan-handeye>")
  add_dependencies(test_app_handeye scrubplan-handeye)
  # The round trip also writes app_handeye/pairs.json for the tests below.
  add_test(NAME app.handeye.round_trip COMMAND test_app_handeye)
  set_tests_properties(app.handeye.round_trip PROPERTIES LABELS app
    FIXTURES_SETUP scrubplan_handeye_pairs)
  file(WRITE ${_he_dir}/two.json "{\"pairs\": [{\"base_T_flange\": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], \"camera_T_target\": [[1,0,0,0],[0,1,0,0],[0,0,1,1],[0,0,0,1]]}, {\"base_T_flange\": [[1,0,0,0.1],[0,1,0,0],[0,0,1,0],[0,0,0,1]], \"camera_T_target\": [[1,0,0,0.1],[0,1,0,0],[0,0,1,1],[0,0,0,1]]}]}\n")
  file(WRITE ${_he_dir}/bad_row.json "{\"pairs\": [{\"base_T_flange\": [[1,0,0,0],[0,1,0,0],[0,0,1,0]], \"camera_T_target\": [[1,0,0,0],[0,1,0,0],[0,0,1,1],[0,0,0,1]]}]}\n")
  file(WRITE ${_he_dir}/not_json.json "pairs: 1\n")
  function(scrubplan_handeye_test name rc)
    add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:scrubplan-handeye>
      -DEXPECT_RC=${rc} ${ARGN} -P ${CMAKE_CURRENT_SOURCE_DIR}/app/expect.cmake)
    set_tests_properties(${name} PROPERTIES LABELS app)
  endfunction()
  scrubplan_handeye_test(app.handeye.help 0 "-DARGS=--help" "-DEXPECT_STDOUT=metres")
  scrubplan_handeye_test(app.handeye.default 0
    "-DARGS=--in|${_he_dir}/pairs.json|--out|${_he_dir}/default.json"
    "-DEXPECT_STDOUT=10 pairs \\(45 motions\\), eye-to-hand, refine \\(seed park.*base_T_camera.*residuals.*rotation rms.*pair 9"
    -DEXPECT_FILE=${_he_dir}/default.json "-DEXPECT_FILE_HEAD=^{\n \"base_T_camera\": \\[")
  set_tests_properties(app.handeye.default PROPERTIES FIXTURES_REQUIRED scrubplan_handeye_pairs)
  scrubplan_handeye_test(app.handeye.missing_file 2
    "-DARGS=--in|${_he_dir}/nope.json|--out|${_he_dir}/x1.json" "-DEXPECT_STDERR=nope.json: cannot open"
    -DEXPECT_NO_FILE=${_he_dir}/x1.json)
  scrubplan_handeye_test(app.handeye.not_json 2
    "-DARGS=--in|${_he_dir}/not_json.json|--out|${_he_dir}/x2.json" "-DEXPECT_STDERR=not_json.json: not JSON"
    -DEXPECT_NO_FILE=${_he_dir}/x2.json)
  scrubplan_handeye_test(app.handeye.bad_row 2
    "-DARGS=--in|${_he_dir}/bad_row.json|--out|${_he_dir}/x3.json"
    "-DEXPECT_STDERR=bad_row.json: pairs\\[0\\]: \"base_T_flange\" must be a list of 4 rows"
    -DEXPECT_NO_FILE=${_he_dir}/x3.json)
  scrubplan_handeye_test(app.handeye.too_few_pairs 3
    "-DARGS=--in|${_he_dir}/two.json|--out|${_he_dir}/x4.json" "-DEXPECT_STDERR=too few pairs: 2 pose pair"
    -DEXPECT_NO_FILE=${_he_dir}/x4.json)
  scrubplan_handeye_test(app.handeye.bad_setup 2
    "-DARGS=--in|${_he_dir}/two.json|--setup|eye-on-hand|--out|${_he_dir}/x5.json" "-DEXPECT_STDERR=--setup"
    -DEXPECT_NO_FILE=${_he_dir}/x5.json)
  scrubplan_handeye_test(app.handeye.bad_method 2
    "-DARGS=--in|${_he_dir}/two.json|--method|magic|--out|${_he_dir}/x6.json" "-DEXPECT_STDERR=--method"
    -DEXPECT_NO_FILE=${_he_dir}/x6.json)
  scrubplan_handeye_test(app.handeye.unwritable 2
    "-DARGS=--in|${_he_dir}/pairs.json|--out|${_he_dir}/no/such/dir/o.json" "-DEXPECT_STDERR=cannot open for writing")
  set_tests_properties(app.handeye.unwritable PROPERTIES FIXTURES_REQUIRED scrubplan_handeye_pairs)
endif()
# test_arm: the RM-65-B URDF chain against the closed form.
target_link_libraries(test_arm PRIVATE scrubplan::io)
target_compile_definitions(test_arm PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

# ---- streaming: FIFO, two-thread streamer, segmented planner, stream into the simulator -------
scrubplan_add_test(test_streaming scrubplan::robot scrubplan::io)
target_compile_definitions(test_streaming PRIVATE SCRUBPLAN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
# The crash-point sweep (issue 21): a fault at every message index, both generations. Not in the
# threads label (TSan): its races are test_streaming's; the asan preset sweeps every 3rd index.
scrubplan_add_test(test_fault_sweep scrubplan::robot)
# Label `stress`: the timing-strict variants of the streaming fault tests (Catch tag [.timing],
# hidden from the discovered unit tests), bounds that hold on an idle machine without a
# sanitizer. Not in the test presets (tsan runs label threads only; default and asan exclude
# stress); by hand: ctest --test-dir build/default -L stress.
add_test(NAME stress.streaming_timing COMMAND test_streaming "[timing]" --warn NoTests)
set_tests_properties(stress.streaming_timing PROPERTIES LABELS stress TIMEOUT 300)
# plan/tracking.hpp's time-aligned figure (its path distance is tested in test_streaming), with the
# simulator's model in virtual time.
scrubplan_add_test(test_tracking scrubplan::robot)

# ---- scrubplan-run (issue 5 §4): dry runs, bad input, and runs against rm65-sim on loopback ---
if(TARGET scrubplan-run AND TARGET rm65-sim)
  set(_run_dir ${CMAKE_CURRENT_BINARY_DIR}/app_run)
  file(MAKE_DIRECTORY ${_run_dir})
  function(scrubplan_run_test name rc)
    scrubplan_expect_test(scrubplan-run ${name} ${rc} ${ARGN})
  endfunction()
  # With the simulator: scripts/with-sim.sh starts rm65-sim (SIM_ARGS) on an ephemeral port and
  # passes it as @PORT@.
  function(scrubplan_loopback_test name rc sim_args)
    add_test(NAME ${name} COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/with-sim.sh
      $<TARGET_FILE:rm65-sim> "${sim_args}" ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:scrubplan-run>
      -DEXPECT_RC=${rc} ${ARGN} -P ${CMAKE_CURRENT_SOURCE_DIR}/app/expect.cmake)
    set_tests_properties(${name} PROPERTIES LABELS app TIMEOUT 180)
  endfunction()
  scrubplan_run_test(app.run.help 0 "-DARGS=--help" "-DEXPECT_STDOUT=--segment-points.*--dry-run")
  scrubplan_run_test(app.run.no_robot 2 "-DARGS=--lines|4" "-DEXPECT_STDERR=--robot HOST:PORT")
  scrubplan_run_test(app.run.bad_endpoint 2 "-DARGS=--robot|nowhere" "-DEXPECT_STDERR=expected HOST:PORT")
  scrubplan_run_test(app.run.bad_camera 2 "-DARGS=--camera|webcam|--dry-run"
    "-DEXPECT_STDERR=--camera: expected virtual")
  scrubplan_run_test(app.run.openni2_no_device 2 "-DARGS=--camera|openni2|--dry-run"
    "-DEXPECT_STDERR=openni2: (no depth camera found|this scrubplan-run was built without OpenNI2)")
  # libOpenNI2's dlopen'ed drivers keep allocations past OpenNI::shutdown() (unknown modules in
  # LeakSanitizer's report, none of ours): no leak check for this one run under ASan.
  set_tests_properties(app.run.openni2_no_device PROPERTIES ENVIRONMENT
    "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1")
  scrubplan_run_test(app.run.refused_link 4 "-DARGS=--robot|127.0.0.1:1|--lines|4"
    "-DEXPECT_STDERR=link failed: --robot 127.0.0.1:1: .*nothing was sent")
  # Plan both ways on the default scene (no robot): the Table 1 comparison.
  scrubplan_run_test(app.run.dry_run 0 "-DARGS=--dry-run"
    "-DEXPECT_STDOUT=20 lines, 22 chunks, [0-9]+ setpoints planned.*out of reach +[0-9]+ samples trimmed.*time to first command.*Table 1.*before motion.*to completion")
  # A depth image planned from itself (the segmented planner on its DepthView); the baseline on
  # this placement fails as too long (see app.plan.depth_tiff_robot_too_long), reported in Table 1.
  scrubplan_run_test(app.run.dry_run_depth 0
    "-DARGS=--camera|file:${_d}/frame_20121214T142256.332395_depth.tiff|--intrinsics|${_d}/frame_20121214T142256.332395.xml|--dry-run|--smooth-window|10"
    "-DEXPECT_STDOUT=planned from the 16-bit depth image itself.*time to first command.*plan everything first failed: the motion would take")
  scrubplan_run_test(app.run.unreachable 3
    "-DARGS=--dry-run|--lines|6|--base-T-camera|${_plan_dir}/far_pose.json"
    "-DEXPECT_STDERR=unreachable: no line within the arm's reach: every sample of 6 lines trimmed")
  # A short run (a patch between the shoulder blades, 2 lines): every setpoint acknowledged, no
  # underrun, the tracking error against the simulator's log below 0.5 mm.
  set(_short "--roi|290|220|350|300")
  string(REPLACE "|290|220|350|300" "|290,220,350,300" _short "${_short}")
  scrubplan_loopback_test(app.run.loopback_gen3 0 "--log|${_run_dir}/exec3.csv"
    "-DARGS=--robot|127.0.0.1:@PORT@|${_short}|--lines|2|--move-v|50|--sim-log|${_run_dir}/exec3.csv"
    "-DEXPECT_STDOUT=controller RM65-BI V[0-9.]+, generation 3 \\(found\\).*realtime push +to 127\\.0\\.0\\.1:[0-9]+ every 5 ms.*live error [0-9.]+ mm \\(max [0-9.]+\\).*live error +max [0-9]+\\.[0-9]*[1-9][0-9]* mm over [0-9]+ datagrams.*motion +[0-9.]+ s streaming \\([0-9]+ setpoints sent, [0-9]+ acknowledged.*0 underruns.*tracking +TCP vs planned path: max 0\\.[0-4][0-9]* mm.*live tracking +from the realtime push \\([0-9]+ datagrams\\): TCP vs planned path max 0\\.[0-4][0-9]* mm.*cross-check +push vs simulator log: path max differs by 0\\.0[0-4][0-9]* mm")
  # The realtime push stops mid-stream: a fault (slow stop, exit 4, the stop point named).
  scrubplan_loopback_test(app.run.push_stops 4 "--push-stop-after|300"
    "-DARGS=--robot|127.0.0.1:@PORT@|${_short}|--lines|2|--move-v|50|--no-compare"
    "-DEXPECT_STDERR=stream sink failed: realtime push stopped: no datagram for [0-9]+ ms \\(bound 200 ms\\); slow stop confirmed.*the arm stopped at q = ")
  # A controller whose work frame is not its base: refused before anything moves.
  scrubplan_loopback_test(app.run.work_frame_refused 2 "--work-frame|0.1,0,0,0,0,0"
    "-DARGS=--robot|127.0.0.1:@PORT@|${_short}|--lines|2|--no-compare"
    "-DEXPECT_STDERR=the controller's work frame 'work1' is not its base frame.*--camera-in-work-frame")
  # The link dropped mid-stream (2nd generation, found from the controller's software info):
  # slow stop, exit 4, the stop index named.
  scrubplan_loopback_test(app.run.loopback_drop 4 "--generation|2|--drop-after|300"
    "-DARGS=--robot|127.0.0.1:@PORT@|${_short}|--lines|2|--move-v|50"
    "-DEXPECT_STDERR=stream sink failed: .*slow stop (confirmed|sent, unconfirmed); last acknowledged setpoint [0-9]+ of [0-9]+ sent")
  # The link dropped during the move to the start (after the first movej): the run reconnects,
  # slow-stops and names where the arm came to rest (issue 21).
  scrubplan_loopback_test(app.run.loopback_drop_move 4 "--drop-on-command|movej"
    "-DARGS=--robot|127.0.0.1:@PORT@|${_short}|--lines|2|--move-v|50|--no-compare"
    "-DEXPECT_STDERR=stream sink failed: disconnected: the controller closed the link; slow stop confirmed; last acknowledged setpoint none of 0 sent.*the arm stopped at q = ")
  # Ctrl-C during a slow move to the start (v = 1 %: tens of seconds) stops the arm at once.
  add_test(NAME app.run.sigint_move COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/with-sim.sh
    $<TARGET_FILE:rm65-sim> "" ${CMAKE_COMMAND} -DAPP=timeout -DEXPECT_RC=4
    "-DARGS=--preserve-status|-s|INT|8|$<TARGET_FILE:scrubplan-run>|--robot|127.0.0.1:@PORT@|${_short}|--lines|2|--move-v|1|--no-compare"
    "-DEXPECT_STDERR=stream cancelled: cancelled \\(the move to the first setpoint('s via point)?: interrupted while moving\\); slow stop confirmed; last acknowledged setpoint none of 0 sent.*the arm stopped at q = "
    -P ${CMAKE_CURRENT_SOURCE_DIR}/app/expect.cmake)
  set_tests_properties(app.run.sigint_move PROPERTIES LABELS app TIMEOUT 180)
endif()
