# socnav_eval_stats: pooling of per-run counts (no simulator; the server links it).
add_library(socnav_eval_stats stats.cc)
target_include_directories(socnav_eval_stats PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_eval_stats PUBLIC nlohmann_json::nlohmann_json)
socnav_test(eval_stats_test SOURCES stats_test.cc LIBS socnav_eval_stats)

# socnav_eval_actor: the plain Eigen/C++ SAC actor read from policy.json (no torch, no simulator).
add_library(socnav_eval_actor mlp_actor.cc)
target_include_directories(socnav_eval_actor PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_eval_actor PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen)
socnav_test(mlp_actor_test SOURCES mlp_actor_test.cc LIBS socnav_eval_actor)

# socnav_eval: the evaluation protocol (needs the environment).
if(TARGET socnav_env)
  add_library(socnav_eval policy.cc eval_job.cc)
  target_include_directories(socnav_eval PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(socnav_eval PUBLIC socnav_base socnav_env socnav_eval_stats socnav_eval_actor)
  if(TARGET socnav_layout)
    target_link_libraries(socnav_eval PUBLIC socnav_layout)
  endif()
  socnav_test(eval_job_test SOURCES eval_job_test.cc LIBS socnav_eval)
  if(TARGET socnav_rl_torch)
    # Cross-check of the three actor paths (torch module, TorchScript export, Eigen actor).
    socnav_test(policy_export_test SOURCES policy_export_test.cc LIBS socnav_eval socnav_rl_torch)
  endif()
endif()
