// Small helpers shared by the kernels: the OpenMP thread count and the one
// softening law every gravity kernel uses. Pure functions; no Python types.
#pragma once
#include <cmath>

#if defined(CODES_HAVE_OPENMP)
#include <omp.h>
#endif

namespace codes {

// Threads for a parallel region: `threads` when > 0, else OpenMP's default; 1 without OpenMP.
inline int thread_count(int threads) {
#if defined(CODES_HAVE_OPENMP)
  return threads > 0 ? threads : omp_get_max_threads();
#else
  (void)threads;
  return 1;
#endif
}

// GADGET-2 spline softening (Springel, Yoshida & White 2001 eq. A1; Springel
// 2005 eq. 4), u = r/h, h = 2.8 eps: f with a = -G m r_vec f, and w with
// phi = G m w; exactly Newtonian for r >= h.
inline void spline_fw(double r2, double h, double& f, double& w) {
  const double r = std::sqrt(r2);
  if (r >= h) {
    const double rinv = 1.0 / r;
    f = rinv * rinv * rinv;
    w = -rinv;
    return;
  }
  const double hinv = 1.0 / h;
  const double h3inv = hinv * hinv * hinv;
  const double u = r * hinv;
  if (u < 0.5) {
    f = h3inv * (32.0 / 3.0 + u * u * (32.0 * u - 38.4));
    w = hinv * (-2.8 + u * u * (16.0 / 3.0 + u * u * (6.4 * u - 9.6)));
  } else {
    f = h3inv * (64.0 / 3.0 - 48.0 * u + 38.4 * u * u - 32.0 / 3.0 * u * u * u -
                 1.0 / 15.0 / (u * u * u));
    w = hinv * (1.0 / (15.0 * u) - 3.2 +
                u * u * (32.0 / 3.0 + u * (-16.0 + u * (9.6 - 32.0 / 15.0 * u))));
  }
}

}  // namespace codes
