// Direct summation kernel (see include/codes/direct_sum.hpp).
#include "codes/direct_sum.hpp"

#include "codes/common.hpp"

#include <cmath>
#include <vector>

#if defined(CODES_HAVE_OPENMP)
#include <omp.h>
#endif

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define DIRECT_HAVE_AVX512 1
#include <immintrin.h>
#endif

namespace direct {
namespace {

// Scalar loop, any softening: the portable path and the AVX-512 kernel's tail.
template <Softening S>
void one_target(const Params& p, const double* xi, std::int64_t self,
                std::int64_t j0, std::int64_t j1, const double* sx,
                const double* sy, const double* sz, const double* sm,
                double* out) {
  const double eps2 = p.eps * p.eps;
  const double h = 2.8 * p.eps;
  double ax = 0, ay = 0, az = 0, phi = 0;
  for (std::int64_t j = j0; j < j1; ++j) {
    if (j == self) continue;
    const double dx = sx[j] - xi[0], dy = sy[j] - xi[1], dz = sz[j] - xi[2];
    const double r2 = dx * dx + dy * dy + dz * dz;
    double f, w;
    if constexpr (S == Softening::plummer) {
      const double rinv = 1.0 / std::sqrt(r2 + eps2);
      f = rinv * rinv * rinv;
      w = -rinv;
    } else {
      codes::spline_fw(r2, h, f, w);
    }
    const double mf = sm[j] * f;
    ax += mf * dx;
    ay += mf * dy;
    az += mf * dz;
    phi += sm[j] * w;
  }
  out[0] += ax;
  out[1] += ay;
  out[2] += az;
  out[3] += phi;
}

#ifdef DIRECT_HAVE_AVX512
// Plummer kernel on 8 sources x 4 targets per iteration. 1/sqrt comes from
// vrsqrt14pd (rel. error < 2^-14) refined by two Newton-Raphson steps
// y <- y (3 - r2 y^2)/2, which brings it to ~1 ulp (error squares each step:
// 2^-14 -> 2^-28 -> 2^-56), so results match the scalar loop to round-off.
__attribute__((target("avx512f"))) inline __m512d rsqrt_nr(__m512d r2) {
  const __m512d half = _mm512_set1_pd(0.5), three = _mm512_set1_pd(3.0);
  __m512d y = _mm512_rsqrt14_pd(r2);
  y = _mm512_mul_pd(_mm512_mul_pd(half, y),
                    _mm512_fnmadd_pd(_mm512_mul_pd(r2, y), y, three));
  y = _mm512_mul_pd(_mm512_mul_pd(half, y),
                    _mm512_fnmadd_pd(_mm512_mul_pd(r2, y), y, three));
  return y;
}

constexpr int TG = 4;  // targets per group: independent chains for the FMA ports

__attribute__((target("avx512f"))) void plummer_group_avx512(
    const Params& p, const double* const* xi, const std::int64_t* self,
    std::int64_t N, const double* sx, const double* sy, const double* sz,
    const double* sm, double* const* out) {
  const __m512d eps2 = _mm512_set1_pd(p.eps * p.eps);
  __m512d X[TG], Y[TG], Z[TG], AX[TG], AY[TG], AZ[TG], PH[TG];
  for (int k = 0; k < TG; ++k) {
    X[k] = _mm512_set1_pd(xi[k][0]);
    Y[k] = _mm512_set1_pd(xi[k][1]);
    Z[k] = _mm512_set1_pd(xi[k][2]);
    AX[k] = AY[k] = AZ[k] = PH[k] = _mm512_setzero_pd();
  }
  const std::int64_t nfull = N / 8;
  for (std::int64_t b = 0; b <= nfull; ++b) {
    const std::int64_t j = 8 * b;
    __mmask8 lanes = 0xFF;
    if (b == nfull) {
      if (j == N) break;
      lanes = static_cast<__mmask8>((1u << (N - j)) - 1u);
    }
    bool special = (b == nfull);
    for (int k = 0; k < TG; ++k) special |= (self[k] >= j && self[k] < j + 8);
    const __m512d xj = _mm512_maskz_loadu_pd(lanes, sx + j);
    const __m512d yj = _mm512_maskz_loadu_pd(lanes, sy + j);
    const __m512d zj = _mm512_maskz_loadu_pd(lanes, sz + j);
    const __m512d mj = _mm512_maskz_loadu_pd(lanes, sm + j);
    for (int k = 0; k < TG; ++k) {
      const __m512d dx = _mm512_sub_pd(xj, X[k]);
      const __m512d dy = _mm512_sub_pd(yj, Y[k]);
      const __m512d dz = _mm512_sub_pd(zj, Z[k]);
      __m512d r2 = _mm512_fmadd_pd(dx, dx, eps2);
      r2 = _mm512_fmadd_pd(dy, dy, r2);
      r2 = _mm512_fmadd_pd(dz, dz, r2);
      const __m512d rinv = rsqrt_nr(r2);
      __m512d mr = _mm512_mul_pd(mj, rinv);
      __m512d mr3 = _mm512_mul_pd(mr, _mm512_mul_pd(rinv, rinv));
      if (special) {
        __mmask8 m = lanes;
        if (self[k] >= j && self[k] < j + 8)
          m &= static_cast<__mmask8>(~(1u << (self[k] - j)));
        mr = _mm512_maskz_mov_pd(m, mr);
        mr3 = _mm512_maskz_mov_pd(m, mr3);
      }
      AX[k] = _mm512_fmadd_pd(mr3, dx, AX[k]);
      AY[k] = _mm512_fmadd_pd(mr3, dy, AY[k]);
      AZ[k] = _mm512_fmadd_pd(mr3, dz, AZ[k]);
      PH[k] = _mm512_sub_pd(PH[k], mr);
    }
  }
  for (int k = 0; k < TG; ++k) {
    out[k][0] += _mm512_reduce_add_pd(AX[k]);
    out[k][1] += _mm512_reduce_add_pd(AY[k]);
    out[k][2] += _mm512_reduce_add_pd(AZ[k]);
    out[k][3] += _mm512_reduce_add_pd(PH[k]);
  }
}
#endif

bool cpu_has_avx512() {
#ifdef DIRECT_HAVE_AVX512
  static const bool has = __builtin_cpu_supports("avx512f");
  return has;
#else
  return false;
#endif
}

}  // namespace

bool simd_available() { return cpu_has_avx512(); }

void accelerations(const Params& p, std::int64_t M, const double* tpos,
                   const std::int64_t* self_index, std::int64_t N,
                   const double* spos, const double* smass, double* acc,
                   double* pot) {
  // Sources to structure-of-arrays once per call: O(N) next to O(N M).
  std::vector<double> soa(4 * static_cast<std::size_t>(N));
  double* sx = soa.data();
  double* sy = sx + N;
  double* sz = sy + N;
  double* sm = sz + N;
  for (std::int64_t j = 0; j < N; ++j) {
    sx[j] = spos[3 * j];
    sy[j] = spos[3 * j + 1];
    sz[j] = spos[3 * j + 2];
    sm[j] = smass[j];
  }
  const bool vec = p.simd && p.softening == Softening::plummer && cpu_has_avx512();
  const std::int64_t group = vec ? 4 : 1;
  const std::int64_t ngroups = (M + group - 1) / group;
#if defined(CODES_HAVE_OPENMP)
  const int nthreads = p.threads > 0 ? p.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 16) num_threads(nthreads)
#endif
  for (std::int64_t g = 0; g < ngroups; ++g) {
    const std::int64_t i0 = g * group;
    double res[4][4] = {};
#ifdef DIRECT_HAVE_AVX512
    if (vec) {
      const double* xi[4];
      std::int64_t self[4];
      double* out[4];
      for (int k = 0; k < 4; ++k) {
        // Pad a short last group by repeating its first target.
        const std::int64_t i = (i0 + k < M) ? i0 + k : i0;
        xi[k] = tpos + 3 * i;
        self[k] = self_index ? self_index[i] : -1;
        out[k] = res[k];
      }
      plummer_group_avx512(p, xi, self, N, sx, sy, sz, sm, out);
    } else
#endif
    {
      const std::int64_t self = self_index ? self_index[i0] : -1;
      if (p.softening == Softening::plummer)
        one_target<Softening::plummer>(p, tpos + 3 * i0, self, 0, N, sx, sy, sz, sm, res[0]);
      else
        one_target<Softening::spline>(p, tpos + 3 * i0, self, 0, N, sx, sy, sz, sm, res[0]);
    }
    for (std::int64_t k = 0; k < group && i0 + k < M; ++k) {
      const std::int64_t i = i0 + k;
      acc[3 * i] = p.G * res[k][0];
      acc[3 * i + 1] = p.G * res[k][1];
      acc[3 * i + 2] = p.G * res[k][2];
      pot[i] = p.G * res[k][3];
    }
  }
}

}  // namespace direct
