# bench_server: latency of /curves and /results with 1,000,000 stored metric points, and wrk on a small GET.
if(TARGET socnav_server_lib)
  add_executable(bench_server ${CMAKE_CURRENT_LIST_DIR}/bench_server.cc)
  target_link_libraries(bench_server PRIVATE socnav_server_lib)
  target_compile_definitions(bench_server PRIVATE SOCNAVD_PATH="$<TARGET_FILE:socnavd>")
  add_dependencies(bench_server socnavd)
endif()
