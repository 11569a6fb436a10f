# socnavd: the experiment daemon. Links no Box2D, OMPL or torch: layouts (socnav_layout) and result pooling
# (socnav_eval_stats) only; job specs are checked by a `socnav-worker validate` child process.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/openapi.json SOCNAV_OPENAPI_JSON)
configure_file(openapi.cc.in ${CMAKE_CURRENT_BINARY_DIR}/openapi.cc @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS openapi.json)

# socnav_report: the reproduction report (the paper's table bundled at build time; no store, no HTTP).
file(READ ${PROJECT_SOURCE_DIR}/configs/paper/results.csv SOCNAV_PAPER_CSV)
configure_file(paper_table.cc.in ${CMAKE_CURRENT_BINARY_DIR}/paper_table.cc @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/configs/paper/results.csv)
add_library(socnav_report STATIC report.cc ${CMAKE_CURRENT_BINARY_DIR}/paper_table.cc)
target_include_directories(socnav_report PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_report PUBLIC socnav_base socnav_eval_stats nlohmann_json::nlohmann_json)

add_library(socnav_server_lib STATIC
  sqlite.cc store.cc spec.cc options.cc results.cc scheduler.cc local_executor.cc slurm_executor.cc job_validator.cc
  http_server.cc logging.cc api.cc
  ${CMAKE_CURRENT_BINARY_DIR}/openapi.cc)
target_include_directories(socnav_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_server_lib PUBLIC socnav_base socnav_layout socnav_eval_stats socnav_report
  nlohmann_json::nlohmann_json SQLite::SQLite3 PkgConfig::HTTPLIB Threads::Threads)

add_executable(socnavd main.cc)
target_link_libraries(socnavd PRIVATE socnav_server_lib)
target_compile_definitions(socnavd PRIVATE SOCNAV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

socnav_test(server_spec_test SOURCES spec_test.cc LIBS socnav_server_lib)
socnav_test(server_store_test SOURCES store_test.cc LIBS socnav_server_lib)

# socnav-report: the reproduction report from a socnavd data folder or from exported experiments.
add_executable(socnav-report report_main.cc)
target_link_libraries(socnav-report PRIVATE socnav_server_lib)

socnav_test(server_report_test SOURCES report_test.cc LIBS socnav_report socnav_server_lib)
socnav_test(server_options_test SOURCES options_test.cc LIBS socnav_server_lib)
socnav_test(server_logging_test SOURCES logging_test.cc LIBS socnav_server_lib)
socnav_test(server_local_executor_test SOURCES local_executor_test.cc LIBS socnav_server_lib)
