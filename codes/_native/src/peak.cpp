// FMA throughput probe (see include/codes/peak.hpp).
#include "codes/peak.hpp"

#if defined(CODES_HAVE_OPENMP)
#include <omp.h>
#endif
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define PEAK_X86 1
#endif

namespace peak {
namespace {
#ifdef PEAK_X86
// 16 accumulators hide the 4-cycle FMA latency on two FMA ports.
__attribute__((target("avx512f"))) double chains_avx512(std::int64_t n) {
  __m512d acc[16];
  const __m512d a = _mm512_set1_pd(0.999999999), b = _mm512_set1_pd(1e-9);
  for (int k = 0; k < 16; ++k) acc[k] = _mm512_set1_pd(1.0 + k);
  for (std::int64_t i = 0; i < n; ++i)
    for (int k = 0; k < 16; ++k) acc[k] = _mm512_fmadd_pd(acc[k], a, b);
  __m512d s = acc[0];
  for (int k = 1; k < 16; ++k) s = _mm512_add_pd(s, acc[k]);
  return _mm512_reduce_add_pd(s);
}
__attribute__((target("avx2,fma"))) double chains_avx2(std::int64_t n) {
  __m256d acc[16];
  const __m256d a = _mm256_set1_pd(0.999999999), b = _mm256_set1_pd(1e-9);
  for (int k = 0; k < 16; ++k) acc[k] = _mm256_set1_pd(1.0 + k);
  for (std::int64_t i = 0; i < n; ++i)
    for (int k = 0; k < 16; ++k) acc[k] = _mm256_fmadd_pd(acc[k], a, b);
  __m256d s = acc[0];
  for (int k = 1; k < 16; ++k) s = _mm256_add_pd(s, acc[k]);
  alignas(32) double o[4];
  _mm256_store_pd(o, s);
  return o[0] + o[1] + o[2] + o[3];
}
#endif
}  // namespace

double fma_flops(std::int64_t iterations, int threads, int& vector_width) {
#ifdef PEAK_X86
  vector_width = __builtin_cpu_supports("avx512f") ? 8
                 : (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) ? 4
                                                                                       : 0;
#else
  vector_width = 0;
#endif
  if (vector_width == 0) return 0.0;  // no FMA vector unit known: not measured
  double sink = 0.0;
#if defined(CODES_HAVE_OPENMP)
#pragma omp parallel num_threads(threads > 0 ? threads : omp_get_max_threads()) reduction(+ : sink)
#endif
  {
#ifdef PEAK_X86
    sink += vector_width == 8 ? chains_avx512(iterations) : chains_avx2(iterations);
#endif
  }
  int used = 1;
#if defined(CODES_HAVE_OPENMP)
  used = threads > 0 ? threads : omp_get_max_threads();
#endif
  static volatile double keep;  // keeps the chains from being optimised away
  keep = sink;
  return 2.0 * 16.0 * vector_width * static_cast<double>(iterations) * used;
}
}  // namespace peak
