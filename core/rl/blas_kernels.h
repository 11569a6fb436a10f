// Which BLAS kernels the SAC update runs on.
//
// OpenBLAS picks its kernels once, when it loads: from the CPU it recognises, or from OPENBLAS_CORETYPE when
// that is set (this machine's environment pins it where older OpenBLAS builds compute wrong results with the
// kernels they would pick). The kernels set the order of the floating-point sums, so the same seed gives the
// same results only on the same kernels: a training logs the kernels it ran on and its perf summary records
// them.
#ifndef SOCNAV_CORE_RL_BLAS_KERNELS_H_
#define SOCNAV_CORE_RL_BLAS_KERNELS_H_

#include <string>

namespace socnav::rl {

// OpenBLAS's name for the kernels this process runs ("Haswell", "SkylakeX", ...), or "" when this process's
// BLAS is not OpenBLAS.
std::string BlasCore();

}  // namespace socnav::rl

#endif  // SOCNAV_CORE_RL_BLAS_KERNELS_H_
