# bench_upload: the CPU time of sending a checkpoint to the daemon, the reference path beside today's.
add_executable(bench_upload ${CMAKE_CURRENT_LIST_DIR}/bench_upload.cc ${PROJECT_SOURCE_DIR}/worker/sinks.cc
  ${PROJECT_SOURCE_DIR}/worker/progress.cc)
target_include_directories(bench_upload PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_upload PRIVATE socnav_base nlohmann_json::nlohmann_json PkgConfig::HTTPLIB Threads::Threads)
