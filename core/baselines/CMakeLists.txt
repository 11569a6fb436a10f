# socnav_baselines: the ROS-NAV analogue (costmap + Dijkstra + DWA) and the ORCA robot, as eval policies.
if(TARGET socnav_eval)
  add_library(socnav_baselines costmap.cc ros_nav.cc orca_policy.cc baselines.cc)
  target_include_directories(socnav_baselines PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(socnav_baselines PUBLIC socnav_eval socnav_env socnav_layout socnav_ped_orca)
  socnav_test(costmap_test SOURCES costmap_test.cc LIBS socnav_baselines)
  socnav_test(ros_nav_test SOURCES ros_nav_test.cc LIBS socnav_baselines)
endif()
