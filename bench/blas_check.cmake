# blas_check: the BLAS kernels' name and whether their sgemm is right on this processor (the SAC update's
# products go through it).
if(SOCNAV_BLAS)
  add_executable(blas_check ${CMAKE_CURRENT_LIST_DIR}/blas_check.cc)
  target_link_libraries(blas_check PRIVATE ${SOCNAV_BLAS} ${CMAKE_DL_LIBS})
endif()
