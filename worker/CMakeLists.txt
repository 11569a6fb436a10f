# socnav-worker: runs one job, standalone or for the daemon. Links the job libraries that exist.
add_executable(socnav-worker main.cc jobs.cc sinks.cc progress.cc)
target_include_directories(socnav-worker PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav-worker PRIVATE socnav_base nlohmann_json::nlohmann_json PkgConfig::HTTPLIB
  Threads::Threads)
target_compile_definitions(socnav-worker PRIVATE SOCNAV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(TARGET socnav_rl)
  target_link_libraries(socnav-worker PRIVATE socnav_rl)
  target_compile_definitions(socnav-worker PRIVATE SOCNAV_WORKER_HAS_TRAIN=1)
endif()
if(TARGET socnav_eval)
  target_link_libraries(socnav-worker PRIVATE socnav_eval)
  target_compile_definitions(socnav-worker PRIVATE SOCNAV_WORKER_HAS_EVAL=1)
endif()
