add_library(socnav_env critic_state.cc env_config.cc lidar_history.cc nav_env.cc vector_env.cc)
target_include_directories(socnav_env PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_env PUBLIC socnav_base socnav_layout socnav_ped_orca socnav_ped_router
                      PRIVATE socnav_sim socnav_plan)
socnav_test(env_test SOURCES env_test.cc LIBS socnav_env socnav_plan)
socnav_test(lidar_history_test SOURCES lidar_history_test.cc LIBS socnav_env socnav_sim socnav_layout)

add_executable(socnav-sim sim_main.cc)
target_link_libraries(socnav-sim PRIVATE socnav_env socnav_layout)
