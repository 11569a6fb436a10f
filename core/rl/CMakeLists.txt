find_package(Torch REQUIRED)

# socnav_rl_core: torch-free parts (configs, replay buffer).
add_library(socnav_rl_core train_config.cc replay_buffer.cc)
target_include_directories(socnav_rl_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_rl_core PUBLIC socnav_base)
socnav_test(replay_buffer_test SOURCES replay_buffer_test.cc LIBS socnav_rl_core)

# socnav_rl_torch: the SAC agent, the only code that sees torch headers (sac.h is torch-free: pimpl).
# Each torch translation unit costs ~15-30 s and ~1 GB to compile; a precompiled header shares that.
# sac_fused.cc (the "fused" update engine) is torch-free; it calls the BLAS libtorch links (libblas.so.3).
find_library(SOCNAV_BLAS NAMES libblas.so.3 blas REQUIRED)
add_library(socnav_rl_torch sac.cc sac_fused.cc blas_kernels.cc)
set_source_files_properties(blas_kernels.cc PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
set_source_files_properties(sac_fused.cc PROPERTIES SKIP_PRECOMPILE_HEADERS ON COMPILE_OPTIONS "-O3;-fno-math-errno")
target_include_directories(socnav_rl_torch PUBLIC ${PROJECT_SOURCE_DIR})
find_package(OpenMP REQUIRED)  # the fused engine's second lane sets its BLAS thread count
target_link_libraries(socnav_rl_torch PUBLIC socnav_rl_core PRIVATE ${TORCH_LIBRARIES} ${SOCNAV_BLAS} ${OpenMP_CXX_LIBRARIES})
target_precompile_headers(socnav_rl_torch PRIVATE <torch/torch.h> <torch/script.h>)
socnav_test(sac_test SOURCES sac_test.cc LIBS socnav_rl_torch ${TORCH_LIBRARIES})
target_precompile_headers(sac_test REUSE_FROM socnav_rl_torch)

# socnav_rl: the trainer and the job entry points (need the environment).
if(TARGET socnav_env)
  add_library(socnav_rl trainer.cc train_job.cc)
  target_include_directories(socnav_rl PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(socnav_rl PUBLIC socnav_base socnav_env socnav_rl_core PRIVATE socnav_rl_torch)
  if(TARGET socnav_layout)
    target_link_libraries(socnav_rl PUBLIC socnav_layout)
  endif()
  socnav_test(trainer_test SOURCES trainer_test.cc LIBS socnav_rl socnav_eval)
endif()

# bench_sac: update and actor-forward timings behind the network choice (results in bench/results/).
add_executable(bench_sac sac_bench.cc)
target_link_libraries(bench_sac PRIVATE socnav_rl_torch socnav_eval_actor)

