// blas_check: are this machine's BLAS kernels right, and which are they?
//
//   build/bench/blas_check [--json] [--threads N]
//
// The SAC update's matrix products go through the BLAS's sgemm (the fused engine calls it directly, libtorch
// through its own linking), with kernels OpenBLAS chooses when it loads: from the processor, or from
// OPENBLAS_CORETYPE. A kernel that is wrong for a processor gives a training that is silently wrong, so this
// program runs sgemm, the way the fused engine calls it, on every combination of transposes, beta 0 and 1, and
// sizes from 1 to 300 (the update's batch and layer widths among them), and compares each product with a
// double-precision sum. It prints the kernels' name and the worst error, scaled by sqrt(k) + 1 (float rounding
// gives about 1e-6); the exit status is 1 when that is above 1e-5. Run it once with the environment a
// training will have, e.g. `env -u OPENBLAS_CORETYPE build/bench/blas_check` for the kernels OpenBLAS detects.
#include <dlfcn.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "core/rl/blas_kernels.h"

extern "C" void sgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k,
                       const float* alpha, const float* a, const int* lda, const float* b, const int* ldb,
                       const float* beta, float* c, const int* ldc);

namespace {

void SetThreads(int n) {
  using Fn = void (*)(int);
  if (const auto fn = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) fn(n);
}

// Row-major C (m x n) = op(A) op(B) + beta C, as the fused engine's Gemm computes it through column-major sgemm;
// returns the worst |error| / (sqrt(k) + 1) against a double-precision sum.
double Check(int m, int n, int k, bool ta, bool tb, float beta, std::mt19937& gen) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> a(static_cast<size_t>(m) * k), b(static_cast<size_t>(k) * n), c(static_cast<size_t>(m) * n);
  for (float& x : a) x = u(gen);
  for (float& x : b) x = u(gen);
  for (float& x : c) x = u(gen);
  std::vector<double> want(c.size());
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      double s = beta * static_cast<double>(c[static_cast<size_t>(i) * n + j]);
      for (int p = 0; p < k; ++p) {
        const double x = ta ? a[static_cast<size_t>(p) * m + i] : a[static_cast<size_t>(i) * k + p];
        const double y = tb ? b[static_cast<size_t>(j) * k + p] : b[static_cast<size_t>(p) * n + j];
        s += x * y;
      }
      want[static_cast<size_t>(i) * n + j] = s;
    }
  }
  const int lda = ta ? m : k, ldb = tb ? k : n, ldc = n;
  const char ca = ta ? 'T' : 'N', cb = tb ? 'T' : 'N';
  const float alpha = 1.0f;
  sgemm_(&cb, &ca, &n, &m, &k, &alpha, b.data(), &ldb, a.data(), &lda, &beta, c.data(), &ldc);
  double worst = 0.0;
  for (size_t i = 0; i < c.size(); ++i) {
    worst = std::max(worst, std::abs(static_cast<double>(c[i]) - want[i]) / (std::sqrt(static_cast<double>(k)) + 1.0));
  }
  return worst;
}

}  // namespace

int main(int argc, char** argv) {
  bool json = false;
  int threads = 1;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) {
      json = true;
    } else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
      threads = std::atoi(argv[++i]);
      if (threads < 1) return std::fprintf(stderr, "blas_check: --threads must be >= 1\n"), 2;
    } else {
      std::fprintf(stderr, "usage: blas_check [--json] [--threads N]\n");
      return 2;
    }
  }
  SetThreads(threads);
  const int sizes[] = {1, 2, 3, 7, 16, 31, 64, 128, 143, 256, 257, 300};
  std::mt19937 gen(7);
  double worst = 0.0;
  int calls = 0;
  for (int m : sizes) {
    for (int n : sizes) {
      for (size_t kk = 0; kk < std::size(sizes); kk += 2) {
        for (int t = 0; t < 4; ++t) {
          worst = std::max(worst, Check(m, n, sizes[kk], t & 1, t & 2, t == 3 ? 1.0f : 0.0f, gen));
          ++calls;
        }
      }
    }
  }
  const bool ok = worst <= 1e-5;
  const char* env = std::getenv("OPENBLAS_CORETYPE");
  if (json) {
    std::printf("{\"core\": \"%s\", \"openblas_coretype\": %s%s%s, \"threads\": %d, \"sgemm_calls\": %d, "
                "\"worst_scaled_error\": %.3g, \"ok\": %s}\n",
                socnav::rl::BlasCore().c_str(), env ? "\"" : "", env ? env : "null", env ? "\"" : "", threads, calls, worst,
                ok ? "true" : "false");
  } else {
    std::printf("kernels %s (OPENBLAS_CORETYPE %s), %d thread(s): %d sgemm calls, worst |error| / (sqrt(k) + 1) "
                "= %.3g: %s\n",
                socnav::rl::BlasCore().empty() ? "(not OpenBLAS)" : socnav::rl::BlasCore().c_str(), env ? env : "unset", threads, calls,
                worst, ok ? "right" : "WRONG");
  }
  return ok ? 0 : 1;
}
