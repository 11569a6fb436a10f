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

socnav_test(server_hardening_test SOURCES server_hardening_test.cc LIBS socnav_daemon_harness socnav_server_lib GTest::gtest)
add_dependencies(server_hardening_test socnavd socnav-worker)

socnav_test(server_faults_test SOURCES server_faults_test.cc LIBS socnav_daemon_harness GTest::gtest)
add_dependencies(server_faults_test socnavd socnav-worker)

# fuzz_daemon: a seeded mutation fuzzer of the spec validator and the HTTP request path (tests/fuzz/). A short
# run is a test; longer runs: build/tests/fuzz_daemon --seconds 300.
add_executable(fuzz_daemon fuzz/fuzz_daemon.cc)
target_link_libraries(fuzz_daemon PRIVATE socnav_daemon_harness socnav_server_lib)
add_dependencies(fuzz_daemon socnavd socnav-worker)
add_test(NAME ServerFuzz COMMAND fuzz_daemon --seconds 15 --seed 1 --json --out ${CMAKE_CURRENT_BINARY_DIR}/fuzz-failures)
set_tests_properties(ServerFuzz PROPERTIES ENVIRONMENT "SOCNAV_ROOT=${PROJECT_SOURCE_DIR}" TIMEOUT 120)
