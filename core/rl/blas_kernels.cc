#include "core/rl/blas_kernels.h"

#include <dlfcn.h>

namespace socnav::rl {

std::string BlasCore() {
  // Looked up rather than linked: libblas.so.3 may be another implementation (Debian's alternatives).
  using CoreName = char* (*)();
  const auto name = reinterpret_cast<CoreName>(dlsym(RTLD_DEFAULT, "openblas_get_corename"));
  if (!name) return "";
  const char* s = name();
  return s ? s : "";
}

}  // namespace socnav::rl
