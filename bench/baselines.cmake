# bench_baselines: runs an eval spec with the baselines registered (files as the sink), for bench/results.
if(TARGET socnav_baselines)
  add_executable(bench_baselines ${CMAKE_CURRENT_LIST_DIR}/baselines_main.cc)
  target_link_libraries(bench_baselines PRIVATE socnav_baselines socnav_eval)
endif()
