# Small numbered examples, one scenario each; each is also run as a test.
foreach(_ex 01_fit_and_sample 02_compare_steppers 03_plan_a_frame 04_ik_along_a_path 05_hand_eye
    06_stream_to_sim)
  add_executable(example_${_ex} ${_ex}.cpp)
  target_link_libraries(example_${_ex} PRIVATE scrubplan::io scrubplan_warnings)
  if(_ex STREQUAL "06_stream_to_sim")
    target_link_libraries(example_${_ex} PRIVATE scrubplan::robot)
  endif()
  if(SCRUBPLAN_BUILD_TESTS)
    add_test(NAME example.${_ex} COMMAND example_${_ex})
    set_tests_properties(example.${_ex} PROPERTIES LABELS example)
  endif()
endforeach()
if(SCRUBPLAN_BUILD_TESTS)
  add_test(NAME example.01_fit_and_sample.real COMMAND example_01_fit_and_sample
    ${PROJECT_SOURCE_DIR}/data/five_people_row.csv)
  set_tests_properties(example.01_fit_and_sample.real PROPERTIES LABELS example)
  # A real Kinect cloud of a person seen from behind (data/pcl_kinect, see data/README.md).
  add_test(NAME example.03_plan_a_frame.real COMMAND example_03_plan_a_frame
    ${PROJECT_SOURCE_DIR}/data/pcl_kinect/person.pcd)
  set_tests_properties(example.03_plan_a_frame.real PROPERTIES LABELS example)

endif()
