# Integration tests: the real socnavd and socnav-worker on loopback ports with real short jobs.
add_library(socnav_daemon_harness STATIC daemon_harness.cc)
target_include_directories(socnav_daemon_harness PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_daemon_harness PUBLIC nlohmann_json::nlohmann_json PkgConfig::HTTPLIB Threads::Threads)
target_compile_definitions(socnav_daemon_harness PUBLIC
  SOCNAVD_PATH="$<TARGET_FILE:socnavd>" WORKER_PATH="$<TARGET_FILE:socnav-worker>"
  SOCNAV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

socnav_test(server_integration_test SOURCES server_integration_test.cc LIBS socnav_daemon_harness GTest::gtest)
target_compile_definitions(server_integration_test PRIVATE SOCNAV_REPORT_PATH="$<TARGET_FILE:socnav-report>")
add_dependencies(server_integration_test socnavd socnav-worker socnav-report)

# One ctest entry, one process: the test suite starts its single-node Slurm cluster once for all its tests.
add_executable(slurm_integration_test slurm_integration_test.cc)
target_link_libraries(slurm_integration_test PRIVATE socnav_daemon_harness GTest::gtest GTest::gtest_main)
add_dependencies(slurm_integration_test socnavd socnav-worker)
add_test(NAME SlurmCluster COMMAND slurm_integration_test WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(SlurmCluster PROPERTIES ENVIRONMENT "SOCNAV_ROOT=${PROJECT_SOURCE_DIR}" TIMEOUT 600)

socnav_test(server_hardening_test SOURCES server_hardening_test.cc LIBS socnav_daemon_harness GTest::gtest)
add_dependencies(server_hardening_test socnavd socnav-worker)
