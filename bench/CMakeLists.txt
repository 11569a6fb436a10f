# Benchmarks: programs that print figures (JSON with --json); not tests.
add_executable(bench_sim bench_sim.cc)
target_link_libraries(bench_sim PRIVATE socnav_env socnav_layout)

# bench_orca: one ORCA step alone, replayed from a crowd's recorded inputs.
add_executable(bench_orca bench_orca.cc)
target_link_libraries(bench_orca PRIVATE socnav_env socnav_layout)

# bench_reset: env resets per second through each RRT-Connect implementation.
add_executable(bench_reset bench_reset.cc)
target_link_libraries(bench_reset PRIVATE socnav_env socnav_layout)

# Other benchmarks, each in its own file set.
file(GLOB SOCNAV_BENCH_PARTS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(part ${SOCNAV_BENCH_PARTS})
  include(${part})
endforeach()

# collision_anatomy: how a policy's pedestrian collisions happen (who closed the gap, from where).
if(TARGET socnav_eval AND TARGET socnav_baselines)
  add_executable(collision_anatomy collision_anatomy.cc)
  target_link_libraries(collision_anatomy PRIVATE socnav_eval socnav_baselines socnav_env socnav_layout)
endif()

# bench_eval: evaluation episodes/s (SAC actor, ROS-NAV), the reference path beside today's.
if(TARGET socnav_baselines)
  add_executable(bench_eval bench_eval.cc)
  target_link_libraries(bench_eval PRIVATE socnav_baselines socnav_eval socnav_env socnav_layout)
endif()

# proc_bench: the procedural test benchmark (S over generated test layouts, by feature) and the cost of
# procedural training sets for the environment.
if(TARGET socnav_eval AND TARGET socnav_baselines)
  add_executable(proc_bench proc_bench.cc)
  target_link_libraries(proc_bench PRIVATE socnav_eval socnav_baselines socnav_env socnav_layout)
endif()

# The table scripts (bench/*_table.py) write the published tables: their tests run them on exported
# experiments, episode files and proc_bench outputs made up with figures worked out by hand. scripts/setup.sh
# installs python3.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME LearnerTable COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/learner_table_test.py)
add_test(NAME OutcomesTable COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/outcomes_table_test.py)
add_test(NAME ProcBenchTable COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/proc_bench_table_test.py)
add_test(NAME FamilyFeatureTable COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/family_feature_table_test.py)
