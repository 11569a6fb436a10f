# blas_check: the BLAS kernels' name and whether their sgemm is right on this processor (the SAC update's
# products go through it).
if(SOCNAV_BLAS)
  # blas_kernels.cc (BlasCore) is torch-free: compiled in rather than linking the torch library for it.
  add_executable(blas_check ${CMAKE_CURRENT_LIST_DIR}/blas_check.cc ${PROJECT_SOURCE_DIR}/core/rl/blas_kernels.cc)
  target_include_directories(blas_check PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(blas_check PRIVATE ${SOCNAV_BLAS} ${CMAKE_DL_LIBS})
endif()
