find_package(CLI11 2 REQUIRED)

add_executable(scrubplan-curve scrubplan_curve.cpp)
target_link_libraries(scrubplan-curve PRIVATE scrubplan::io CLI11::CLI11 scrubplan_warnings)

# What scrubplan-plan and scrubplan-run share: frame sources, planning options, arms, exits.
add_library(scrubplan_plan_cli STATIC plan_cli.cpp)
target_link_libraries(scrubplan_plan_cli PUBLIC scrubplan::io CLI11::CLI11
  PRIVATE scrubplan_warnings)

add_executable(scrubplan-plan scrubplan_plan.cpp)
target_link_libraries(scrubplan-plan PRIVATE scrubplan_plan_cli scrubplan_warnings)

if(SCRUBPLAN_INSTALL)
  install(TARGETS scrubplan-curve scrubplan-plan RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES ${PROJECT_SOURCE_DIR}/data/makehuman/base.obj
    ${PROJECT_SOURCE_DIR}/data/makehuman/LICENSE.ASSETS.md
    DESTINATION ${CMAKE_INSTALL_DATADIR}/scrubplan/data/makehuman)
endif()

# rm65-sim: the loopback RM-65 controller simulator (docs/PROTOCOL.md).
add_executable(rm65-sim rm65_sim.cpp)
target_link_libraries(rm65-sim PRIVATE scrubplan::robot CLI11::CLI11 scrubplan_warnings)
if(SCRUBPLAN_INSTALL)
  install(TARGETS rm65-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# scrubplan-handeye: pose pairs -> base_T_camera (issue 4 §4).
add_executable(scrubplan-handeye scrubplan_handeye.cpp)
target_link_libraries(scrubplan-handeye PRIVATE scrubplan::io CLI11::CLI11 scrubplan_warnings)
if(SCRUBPLAN_INSTALL)
  install(TARGETS scrubplan-handeye RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# scrubplan-run: segmented planning + real-time streaming to the RM-65 (issue 5). The OpenNI2
# camera source is compiled when Debian's libopenni2-dev is present.
find_path(SCRUBPLAN_OPENNI2_INCLUDE_DIR OpenNI.h PATH_SUFFIXES openni2)
find_library(SCRUBPLAN_OPENNI2_LIBRARY OpenNI2)
add_executable(scrubplan-run scrubplan_run.cpp run_report.cpp camera_source.cpp)
target_link_libraries(scrubplan-run PRIVATE scrubplan_plan_cli scrubplan::robot scrubplan_warnings)
if(SCRUBPLAN_OPENNI2_INCLUDE_DIR AND SCRUBPLAN_OPENNI2_LIBRARY)
  message(STATUS "scrubplan: scrubplan-run with the OpenNI2 camera (${SCRUBPLAN_OPENNI2_LIBRARY})")
  target_compile_definitions(scrubplan-run PRIVATE SCRUBPLAN_HAVE_OPENNI2=1)
  target_include_directories(scrubplan-run SYSTEM PRIVATE ${SCRUBPLAN_OPENNI2_INCLUDE_DIR})
  target_link_libraries(scrubplan-run PRIVATE ${SCRUBPLAN_OPENNI2_LIBRARY})
else()
  message(STATUS "scrubplan: scrubplan-run without OpenNI2 (libopenni2-dev not found)")
endif()
if(SCRUBPLAN_INSTALL)
  install(TARGETS scrubplan-run RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
