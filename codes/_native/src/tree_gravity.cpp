// Barnes-Hut tree gravity (see include/codes/tree_gravity.hpp).
#include "codes/tree_gravity.hpp"

#include "codes/common.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#if defined(CODES_HAVE_OPENMP)
#include <omp.h>
#endif

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define TREE_HAVE_AVX512 1
#include <immintrin.h>
#endif

namespace tree_gravity {
namespace {

using codes::spline_fw;
using codes::thread_count;

constexpr int W = 8;  // list padding: one AVX-512 register of doubles

// Below these sizes a loop runs on one thread (a parallel region would cost
// more than it saves; on a loaded machine each barrier may wait a scheduler
// slice for a descheduled thread).
constexpr std::int64_t min_parallel_nodes = 4096;
constexpr std::int64_t min_parallel_targets = 2048;

// Mixed precision: node terms run in float32 in units scaled to the group
// (length L = the group box's half-diagonal, mass = the root's mass), for
// nodes whose distance from the group box lies within [L / 16, 1e4 L]. The
// node's d = x - c is formed from positions relative to the group centre, so
// its rounding is ~6e-8 * 16 = 1e-6 relative, and every power g_k of the
// scaled distance and its products with m and S stay inside float32's
// normal range. Closer or farther nodes (single particles next to the
// group, extreme dynamic range) and groups of one point (L = 0) stay in
// double.
constexpr double single_near = 1.0 / 16.0, single_far = 1e4;


// Interaction lists of one target group, structure of arrays, padded to a
// multiple of W with massless entries (eps = 1 keeps them finite). In mixed
// precision, nodes far from the group (see max_single_ratio) go to the
// float32 arrays f[] with positions relative to the group centre, the rest
// to the double arrays.
struct Lists {
  std::vector<double> nx, ny, nz, nm, sxx, syy, szz, sxy, sxz, syz, ntr, ne2;
  std::vector<double> px, py, pz, pm, peps;
  std::vector<std::int64_t> pidx;
  std::vector<float> f[12];  // x, y, z, m, sxx, syy, szz, sxy, sxz, syz, tr, e2
  // what the walk accepted: nodes in double, nodes in float32, leaves
  std::vector<std::int64_t> near, far, leaves;
  bool mixed = false;
  double centre[3] = {0, 0, 0};
  double scale_l = 1, scale_m = 1;  // float32 units of length and mass
  double near2 = 0, far2 = 0;       // squared distances taking float32 terms
  std::size_t nn = 0, nf = 0, np = 0;

  void start(bool mixed_, const double* lo, const double* hi, double root_mass, double root_eps) {
    near.clear();
    far.clear();
    leaves.clear();
    double half_diag2 = 0;
    for (int a = 0; a < 3; ++a) {
      centre[a] = 0.5 * (lo[a] + hi[a]);
      half_diag2 += (0.5 * (hi[a] - lo[a])) * (0.5 * (hi[a] - lo[a]));
    }
    // float32 only where the scaled softening stays far inside its range
    // (eps / L up to 1e15; beyond, e.g. a tiny group with large eps, double)
    mixed = mixed_ && half_diag2 > 0 && root_mass > 0 && root_eps * root_eps < 1e30 * half_diag2;
    scale_l = mixed ? std::sqrt(half_diag2) : 1.0;
    scale_m = mixed ? root_mass : 1.0;
    near2 = half_diag2 * single_near * single_near;
    far2 = half_diag2 * single_far * single_far;
  }
  void accept(std::int64_t i, double d2) { (mixed && d2 >= near2 && d2 <= far2 ? far : near).push_back(i); }

  // Fill the structure-of-arrays lists from the accepted indices, padded to
  // W (double) and 16 (float32) lanes with massless entries (eps = 1 keeps
  // them finite).
  void fill(const Nodes& nd, const Sources& s, bool quad) {
    nn = near.size();
    nf = far.size();
    const std::size_t nnp = (nn + W - 1) / W * W, nfp = (nf + 15) / 16 * 16;
    std::vector<double>* dst[12] = {&nx, &ny, &nz, &nm, &sxx, &syy, &szz, &sxy, &sxz, &syz, &ntr, &ne2};
    for (int k = 0; k < 12; ++k) {
      dst[k]->assign(nnp, k == 11 ? 1.0 : 0.0);
      f[k].assign(nfp, k == 11 ? 1.0f : 0.0f);
    }
    const double il = 1.0 / scale_l, im = 1.0 / scale_m, iq = im * il * il;
    for (std::size_t j = 0; j < nn; ++j) {
      const double* r = nd.rec + rec_width * near[j];
      const double* q = nd.quad + 6 * near[j];
      nx[j] = r[CX];
      ny[j] = r[CY];
      nz[j] = r[CZ];
      nm[j] = r[MASS];
      ne2[j] = r[EPS2];
      if (quad) {
        sxx[j] = q[0], syy[j] = q[1], szz[j] = q[2], sxy[j] = q[3], sxz[j] = q[4], syz[j] = q[5];
        ntr[j] = q[0] + q[1] + q[2];
      }
    }
    // float32, scaled: x' = (x - centre) / L, m' = m / M, S' = S / (M L^2), e2' = e2 / L^2
    for (std::size_t j = 0; j < nf; ++j) {
      const double* r = nd.rec + rec_width * far[j];
      const double* q = nd.quad + 6 * far[j];
      for (int a = 0; a < 3; ++a) f[a][j] = static_cast<float>((r[CX + a] - centre[a]) * il);
      f[3][j] = static_cast<float>(r[MASS] * im);
      f[11][j] = static_cast<float>(r[EPS2] * il * il);
      if (quad) {
        for (int k = 0; k < 6; ++k) f[4 + k][j] = static_cast<float>(q[k] * iq);
        f[10][j] = static_cast<float>((q[0] + q[1] + q[2]) * iq);
      }
    }
    np = 0;
    for (std::int64_t i : leaves) np += static_cast<std::size_t>(nd.end[i] - nd.begin[i]);
    const std::size_t npp = (np + W - 1) / W * W;
    for (auto* v : {&px, &py, &pz, &pm}) v->assign(npp, 0.0);
    peps.assign(npp, 1.0);
    pidx.assign(npp, -2);
    std::size_t j = 0;
    for (std::int64_t i : leaves)
      for (std::int64_t k = nd.begin[i]; k < nd.end[i]; ++k, ++j) {
        px[j] = s.pos[3 * k];
        py[j] = s.pos[3 * k + 1];
        pz[j] = s.pos[3 * k + 2];
        pm[j] = s.mass[k];
        peps[j] = s.eps[k];
        pidx[j] = k;
      }
  }
};

// Scalar node kernel (any softening; spline nodes are Newtonian by the
// opening rule). out = {ax, ay, az, phi}.
void nodes_scalar(const Lists& L, const double* xi, double ei, bool plummer, double* out) {
  double ax = 0, ay = 0, az = 0, ph = 0;
  for (std::size_t j = 0; j < L.nn; ++j) {
    const double dx = xi[0] - L.nx[j], dy = xi[1] - L.ny[j], dz = xi[2] - L.nz[j];
    const double e2 = plummer ? std::max(ei * ei, L.ne2[j]) : 0.0;
    const double r2 = dx * dx + dy * dy + dz * dz + e2;
    const double g1 = 1.0 / std::sqrt(r2);
    const double g2 = g1 * g1;
    const double g3 = g1 * g2, g5 = g3 * g2, g7 = g5 * g2;
    const double sdx = L.sxx[j] * dx + L.sxy[j] * dy + L.sxz[j] * dz;
    const double sdy = L.sxy[j] * dx + L.syy[j] * dy + L.syz[j] * dz;
    const double sdz = L.sxz[j] * dx + L.syz[j] * dy + L.szz[j] * dz;
    const double dsd = dx * sdx + dy * sdy + dz * sdz;
    const double radial = -L.nm[j] * g3 + 1.5 * L.ntr[j] * g5 - 7.5 * dsd * g7;
    ax += radial * dx + 3.0 * g5 * sdx;
    ay += radial * dy + 3.0 * g5 * sdy;
    az += radial * dz + 3.0 * g5 * sdz;
    ph += -L.nm[j] * g1 + 0.5 * L.ntr[j] * g3 - 1.5 * dsd * g5;
  }
  out[0] += ax;
  out[1] += ay;
  out[2] += az;
  out[3] += ph;
}

// Scalar particle kernel, symmetric softening max(eps_i, eps_j) (GADGET-2).
void particles_scalar(const Lists& L, const double* xi, double ei, std::int64_t self,
                      bool plummer, double* out) {
  double ax = 0, ay = 0, az = 0, ph = 0;
  for (std::size_t j = 0; j < L.np; ++j) {
    if (L.pidx[j] == self) continue;
    const double dx = L.px[j] - xi[0], dy = L.py[j] - xi[1], dz = L.pz[j] - xi[2];
    const double e = std::max(ei, L.peps[j]);
    const double r2 = dx * dx + dy * dy + dz * dz;
    double f, w;
    if (plummer) {
      const double rinv = 1.0 / std::sqrt(r2 + e * e);
      f = rinv * rinv * rinv;
      w = -rinv;
    } else {
      spline_fw(r2, 2.8 * e, f, w);
    }
    ax += L.pm[j] * f * dx;
    ay += L.pm[j] * f * dy;
    az += L.pm[j] * f * dz;
    ph += L.pm[j] * w;
  }
  out[0] += ax;
  out[1] += ay;
  out[2] += az;
  out[3] += ph;
}

#if defined(TREE_HAVE_AVX512)
// 1/sqrt to full double precision: 14-bit estimate + two Newton steps
// (as in direct_sum.cpp).
__attribute__((target("avx512f"))) inline __m512d rsqrt_nr(__m512d r2) {
  const __m512d half = _mm512_set1_pd(0.5), three = _mm512_set1_pd(3.0);
  __m512d y = _mm512_rsqrt14_pd(r2);
  y = _mm512_mul_pd(_mm512_mul_pd(half, y), _mm512_fnmadd_pd(_mm512_mul_pd(r2, y), y, three));
  y = _mm512_mul_pd(_mm512_mul_pd(half, y), _mm512_fnmadd_pd(_mm512_mul_pd(r2, y), y, three));
  return y;
}

// NT targets at once share each node's loads (the list is read once per NT).
template <int NT>
__attribute__((target("avx512f"))) void nodes_avx512(const Lists& L, const double* const* xi,
                                                     const double* ei, double* const* out) {
  __m512d X[NT], Y[NT], Z[NT], E2[NT], AX[NT], AY[NT], AZ[NT], PH[NT];
  for (int t = 0; t < NT; ++t) {
    X[t] = _mm512_set1_pd(xi[t][0]);
    Y[t] = _mm512_set1_pd(xi[t][1]);
    Z[t] = _mm512_set1_pd(xi[t][2]);
    E2[t] = _mm512_set1_pd(ei[t] * ei[t]);
    AX[t] = AY[t] = AZ[t] = PH[t] = _mm512_setzero_pd();
  }
  const __m512d c15 = _mm512_set1_pd(1.5), c3 = _mm512_set1_pd(3.0), c75 = _mm512_set1_pd(7.5),
                c05 = _mm512_set1_pd(0.5);
  const std::size_t n = L.nm.size();
  for (std::size_t j = 0; j < n; j += W) {
    const __m512d nx = _mm512_loadu_pd(&L.nx[j]), ny = _mm512_loadu_pd(&L.ny[j]),
                  nz = _mm512_loadu_pd(&L.nz[j]), ne2 = _mm512_loadu_pd(&L.ne2[j]);
    const __m512d sxx = _mm512_loadu_pd(&L.sxx[j]), syy = _mm512_loadu_pd(&L.syy[j]),
                  szz = _mm512_loadu_pd(&L.szz[j]), sxy = _mm512_loadu_pd(&L.sxy[j]),
                  sxz = _mm512_loadu_pd(&L.sxz[j]), syz = _mm512_loadu_pd(&L.syz[j]);
    const __m512d m = _mm512_loadu_pd(&L.nm[j]), tr = _mm512_loadu_pd(&L.ntr[j]);
    for (int t = 0; t < NT; ++t) {
      const __m512d dx = _mm512_sub_pd(X[t], nx);
      const __m512d dy = _mm512_sub_pd(Y[t], ny);
      const __m512d dz = _mm512_sub_pd(Z[t], nz);
      __m512d r2 = _mm512_max_pd(E2[t], ne2);
      r2 = _mm512_fmadd_pd(dx, dx, r2);
      r2 = _mm512_fmadd_pd(dy, dy, r2);
      r2 = _mm512_fmadd_pd(dz, dz, r2);
      const __m512d g1 = rsqrt_nr(r2);
      const __m512d g2 = _mm512_mul_pd(g1, g1);
      const __m512d g3 = _mm512_mul_pd(g1, g2);
      const __m512d g5 = _mm512_mul_pd(g3, g2);
      const __m512d g7 = _mm512_mul_pd(g5, g2);
      const __m512d sdx = _mm512_fmadd_pd(sxx, dx, _mm512_fmadd_pd(sxy, dy, _mm512_mul_pd(sxz, dz)));
      const __m512d sdy = _mm512_fmadd_pd(sxy, dx, _mm512_fmadd_pd(syy, dy, _mm512_mul_pd(syz, dz)));
      const __m512d sdz = _mm512_fmadd_pd(sxz, dx, _mm512_fmadd_pd(syz, dy, _mm512_mul_pd(szz, dz)));
      const __m512d dsd = _mm512_fmadd_pd(dx, sdx, _mm512_fmadd_pd(dy, sdy, _mm512_mul_pd(dz, sdz)));
      // radial = -M g3 + 1.5 tr g5 - 7.5 dsd g7
      __m512d radial = _mm512_fmsub_pd(c15, _mm512_mul_pd(tr, g5), _mm512_mul_pd(m, g3));
      radial = _mm512_fnmadd_pd(c75, _mm512_mul_pd(dsd, g7), radial);
      const __m512d t5 = _mm512_mul_pd(c3, g5);
      AX[t] = _mm512_fmadd_pd(radial, dx, _mm512_fmadd_pd(t5, sdx, AX[t]));
      AY[t] = _mm512_fmadd_pd(radial, dy, _mm512_fmadd_pd(t5, sdy, AY[t]));
      AZ[t] = _mm512_fmadd_pd(radial, dz, _mm512_fmadd_pd(t5, sdz, AZ[t]));
      // phi = -M g1 + 0.5 tr g3 - 1.5 dsd g5
      __m512d p = _mm512_fmsub_pd(c05, _mm512_mul_pd(tr, g3), _mm512_mul_pd(m, g1));
      p = _mm512_fnmadd_pd(c15, _mm512_mul_pd(dsd, g5), p);
      PH[t] = _mm512_add_pd(PH[t], p);
    }
  }
  for (int t = 0; t < NT; ++t) {
    out[t][0] += _mm512_reduce_add_pd(AX[t]);
    out[t][1] += _mm512_reduce_add_pd(AY[t]);
    out[t][2] += _mm512_reduce_add_pd(AZ[t]);
    out[t][3] += _mm512_reduce_add_pd(PH[t]);
  }
}

// Mixed precision (the default): node (far-field) terms in float32, 16 lanes,
// 1/sqrt from a 14-bit estimate and one Newton step (~23 bits). Positions are
// relative to the group centre and differenced in double before the cast, so
// the rounding is ~1e-7 of each term and ~1e-6 of the sum over ~1e3 nodes,
// three orders below the tree's truncation error at theta >= 0.3 (the
// tests bound the difference to the double kernel). Particle-particle terms
// stay in double. The walk runs it with denormals flushed to zero (MXCSR FTZ
// and DAZ): products such as tr(S) g7 of tiny, far nodes fall below
// float32's 1.2e-38, where the hardware's microcode assists made the kernel
// ~7x slower; those terms are ~1e-30 of the field.
template <int NT>
__attribute__((target("avx512f"))) void nodes_avx512_single(const Lists& L, const double* const* xi,
                                                            const double* ei, double* const* out) {
  if (L.nf == 0) return;
  const double il = 1.0 / L.scale_l;
  __m512 X[NT], Y[NT], Z[NT], E2[NT], AX[NT], AY[NT], AZ[NT], PH[NT];
  for (int t = 0; t < NT; ++t) {
    X[t] = _mm512_set1_ps(static_cast<float>((xi[t][0] - L.centre[0]) * il));
    Y[t] = _mm512_set1_ps(static_cast<float>((xi[t][1] - L.centre[1]) * il));
    Z[t] = _mm512_set1_ps(static_cast<float>((xi[t][2] - L.centre[2]) * il));
    E2[t] = _mm512_set1_ps(static_cast<float>(ei[t] * ei[t] * il * il));
    AX[t] = AY[t] = AZ[t] = PH[t] = _mm512_setzero_ps();
  }
  const __m512 c15 = _mm512_set1_ps(1.5f), c3 = _mm512_set1_ps(3.0f), c75 = _mm512_set1_ps(7.5f),
               c05 = _mm512_set1_ps(0.5f), half = _mm512_set1_ps(0.5f), three = _mm512_set1_ps(3.0f);
  const std::size_t n = L.f[0].size();
  const float* f[12];
  for (int k = 0; k < 12; ++k) f[k] = L.f[k].data();
  for (std::size_t j = 0; j < n; j += 16) {
    const __m512 nx = _mm512_loadu_ps(f[0] + j), ny = _mm512_loadu_ps(f[1] + j), nz = _mm512_loadu_ps(f[2] + j);
    const __m512 m = _mm512_loadu_ps(f[3] + j);
    const __m512 sxx = _mm512_loadu_ps(f[4] + j), syy = _mm512_loadu_ps(f[5] + j), szz = _mm512_loadu_ps(f[6] + j),
                 sxy = _mm512_loadu_ps(f[7] + j), sxz = _mm512_loadu_ps(f[8] + j), syz = _mm512_loadu_ps(f[9] + j);
    const __m512 tr = _mm512_loadu_ps(f[10] + j), ne2 = _mm512_loadu_ps(f[11] + j);
    for (int t = 0; t < NT; ++t) {
      const __m512 dx = _mm512_sub_ps(X[t], nx);
      const __m512 dy = _mm512_sub_ps(Y[t], ny);
      const __m512 dz = _mm512_sub_ps(Z[t], nz);
      __m512 r2 = _mm512_max_ps(E2[t], ne2);
      r2 = _mm512_fmadd_ps(dx, dx, r2);
      r2 = _mm512_fmadd_ps(dy, dy, r2);
      r2 = _mm512_fmadd_ps(dz, dz, r2);
      __m512 g1 = _mm512_rsqrt14_ps(r2);
      g1 = _mm512_mul_ps(_mm512_mul_ps(half, g1), _mm512_fnmadd_ps(_mm512_mul_ps(r2, g1), g1, three));
      const __m512 g2 = _mm512_mul_ps(g1, g1);
      const __m512 g3 = _mm512_mul_ps(g1, g2);
      const __m512 g5 = _mm512_mul_ps(g3, g2);
      const __m512 g7 = _mm512_mul_ps(g5, g2);
      const __m512 sdx = _mm512_fmadd_ps(sxx, dx, _mm512_fmadd_ps(sxy, dy, _mm512_mul_ps(sxz, dz)));
      const __m512 sdy = _mm512_fmadd_ps(sxy, dx, _mm512_fmadd_ps(syy, dy, _mm512_mul_ps(syz, dz)));
      const __m512 sdz = _mm512_fmadd_ps(sxz, dx, _mm512_fmadd_ps(syz, dy, _mm512_mul_ps(szz, dz)));
      const __m512 dsd = _mm512_fmadd_ps(dx, sdx, _mm512_fmadd_ps(dy, sdy, _mm512_mul_ps(dz, sdz)));
      __m512 radial = _mm512_fmsub_ps(c15, _mm512_mul_ps(tr, g5), _mm512_mul_ps(m, g3));
      radial = _mm512_fnmadd_ps(c75, _mm512_mul_ps(dsd, g7), radial);
      const __m512 t5 = _mm512_mul_ps(c3, g5);
      AX[t] = _mm512_fmadd_ps(radial, dx, _mm512_fmadd_ps(t5, sdx, AX[t]));
      AY[t] = _mm512_fmadd_ps(radial, dy, _mm512_fmadd_ps(t5, sdy, AY[t]));
      AZ[t] = _mm512_fmadd_ps(radial, dz, _mm512_fmadd_ps(t5, sdz, AZ[t]));
      __m512 p = _mm512_fmsub_ps(c05, _mm512_mul_ps(tr, g3), _mm512_mul_ps(m, g1));
      p = _mm512_fnmadd_ps(c15, _mm512_mul_ps(dsd, g5), p);
      PH[t] = _mm512_add_ps(PH[t], p);
    }
  }
  // back to code units: a = M / L^2 a', phi = M / L phi'
  const double sa = L.scale_m * il * il, sp = L.scale_m * il;
  for (int t = 0; t < NT; ++t) {
    out[t][0] += sa * static_cast<double>(_mm512_reduce_add_ps(AX[t]));
    out[t][1] += sa * static_cast<double>(_mm512_reduce_add_ps(AY[t]));
    out[t][2] += sa * static_cast<double>(_mm512_reduce_add_ps(AZ[t]));
    out[t][3] += sp * static_cast<double>(_mm512_reduce_add_ps(PH[t]));
  }
}

__attribute__((target("avx512f"))) void particles_avx512(const Lists& L, const double* xi,
                                                         double ei, std::int64_t self,
                                                         double* out) {
  const __m512d X = _mm512_set1_pd(xi[0]), Y = _mm512_set1_pd(xi[1]), Z = _mm512_set1_pd(xi[2]);
  const __m512d E = _mm512_set1_pd(ei);
  const __m512i S = _mm512_set1_epi64(self);
  __m512d ax = _mm512_setzero_pd(), ay = ax, az = ax, ph = ax;
  const std::size_t n = L.pm.size();
  for (std::size_t j = 0; j < n; j += W) {
    const __m512d dx = _mm512_sub_pd(_mm512_loadu_pd(&L.px[j]), X);
    const __m512d dy = _mm512_sub_pd(_mm512_loadu_pd(&L.py[j]), Y);
    const __m512d dz = _mm512_sub_pd(_mm512_loadu_pd(&L.pz[j]), Z);
    const __m512d e = _mm512_max_pd(E, _mm512_loadu_pd(&L.peps[j]));
    const __mmask8 keep = _mm512_cmpneq_epi64_mask(_mm512_loadu_si512(&L.pidx[j]), S);
    __m512d r2 = _mm512_mul_pd(e, e);
    r2 = _mm512_fmadd_pd(dx, dx, r2);
    r2 = _mm512_fmadd_pd(dy, dy, r2);
    r2 = _mm512_fmadd_pd(dz, dz, r2);
    // The masked-out self term keeps r2 from being used (it may be 0 at eps = 0).
    r2 = _mm512_mask_mov_pd(_mm512_set1_pd(1.0), keep, r2);
    const __m512d rinv = rsqrt_nr(r2);
    const __m512d mr = _mm512_maskz_mul_pd(keep, _mm512_loadu_pd(&L.pm[j]), rinv);
    const __m512d mr3 = _mm512_mul_pd(mr, _mm512_mul_pd(rinv, rinv));
    ax = _mm512_fmadd_pd(mr3, dx, ax);
    ay = _mm512_fmadd_pd(mr3, dy, ay);
    az = _mm512_fmadd_pd(mr3, dz, az);
    ph = _mm512_sub_pd(ph, mr);
  }
  out[0] += _mm512_reduce_add_pd(ax);
  out[1] += _mm512_reduce_add_pd(ay);
  out[2] += _mm512_reduce_add_pd(az);
  out[3] += _mm512_reduce_add_pd(ph);
}

bool cpu_has_avx512() {
  static const bool has = __builtin_cpu_supports("avx512f");
  return has;
}
#else
bool cpu_has_avx512() { return false; }
#endif

inline double sq(double x) { return x * x; }

// Squared distance from point c to the box [lo, hi].
inline double point_box2(const double* c, const double* lo, const double* hi) {
  const double dx = std::max(0.0, std::max(lo[0] - c[0], c[0] - hi[0]));
  const double dy = std::max(0.0, std::max(lo[1] - c[1], c[1] - hi[1]));
  const double dz = std::max(0.0, std::max(lo[2] - c[2], c[2] - hi[2]));
  return dx * dx + dy * dy + dz * dz;
}

// Squared distance between boxes (0 when they touch or overlap).
inline double box_box2(const double* lo1, const double* hi1, const double* lo2, const double* hi2) {
  const double dx = std::max(0.0, std::max(lo1[0] - hi2[0], lo2[0] - hi1[0]));
  const double dy = std::max(0.0, std::max(lo1[1] - hi2[1], lo2[1] - hi1[1]));
  const double dz = std::max(0.0, std::max(lo1[2] - hi2[2], lo2[2] - hi1[2]));
  return dx * dx + dy * dy + dz * dz;
}

}  // namespace

bool simd_available() { return cpu_has_avx512(); }

double moments(std::int64_t n_nodes, const std::int64_t* begin, const std::int64_t* end,
               const std::int64_t* next, const Sources& s, double theta, double* rec, double* quad,
               double* size, const double* size_ref, int threads) {
  const int nt = thread_count(threads);
  // Opening radius l / theta + delta (stored squared), the node size l, and
  // the growth l / l_ref of node i once its record is complete.
  auto finish = [&](std::int64_t i, double& ratio, std::int64_t& counted) {
    double* r = rec + rec_width * i;
    double l = 0, d2 = 0;
    for (int a = 0; a < 3; ++a) {
      l = std::max(l, r[HI + a] - r[LO + a]);
      d2 += sq(r[CX + a] - 0.5 * (r[LO + a] + r[HI + a]));
    }
    r[OPEN2] = sq(l / theta + std::sqrt(d2));
    if (size) size[i] = l;
    if (size_ref && size_ref[i] > 0) {
      ratio += l / size_ref[i];
      ++counted;
    }
  };
  double ratio = 0;
  std::int64_t counted = 0;
  // Leaves from their particles: two passes (centre of mass, then moments about it).
#pragma omp parallel for num_threads(nt) schedule(static) reduction(+ : ratio, counted) if (n_nodes >= min_parallel_nodes)
  for (std::int64_t i = 0; i < n_nodes; ++i) {
    if (next[i] != i + 1) continue;
    double m = 0, c[3] = {0, 0, 0}, l[3], h[3], e = 0, e2 = 0;
    for (int a = 0; a < 3; ++a) l[a] = h[a] = s.pos[3 * begin[i] + a];
    for (std::int64_t k = begin[i]; k < end[i]; ++k) {
      m += s.mass[k];
      e = std::max(e, s.eps[k]);
      e2 += s.mass[k] * s.eps[k] * s.eps[k];
      for (int a = 0; a < 3; ++a) {
        const double x = s.pos[3 * k + a];
        c[a] += s.mass[k] * x;
        l[a] = std::min(l[a], x);
        h[a] = std::max(h[a], x);
      }
    }
    for (int a = 0; a < 3; ++a) c[a] /= m;
    double q[6] = {0, 0, 0, 0, 0, 0};
    for (std::int64_t k = begin[i]; k < end[i]; ++k) {
      const double x = s.pos[3 * k] - c[0], y = s.pos[3 * k + 1] - c[1], z = s.pos[3 * k + 2] - c[2];
      const double mk = s.mass[k];
      q[0] += mk * x * x;
      q[1] += mk * y * y;
      q[2] += mk * z * z;
      q[3] += mk * x * y;
      q[4] += mk * x * z;
      q[5] += mk * y * z;
    }
    double* r = rec + rec_width * i;
    r[MASS] = m;
    r[EPS] = e;
    r[EPS2] = e2 / m;
    for (int a = 0; a < 3; ++a) {
      r[CX + a] = c[a];
      r[LO + a] = l[a];
      r[HI + a] = h[a];
    }
    for (int a = 0; a < 6; ++a) quad[6 * i + a] = q[a];
    finish(i, ratio, counted);
  }
  // Internal nodes from their children (children follow their parent in
  // pre-order, so a reverse sweep sees them first); parallel-axis theorem.
  auto combine = [&](std::int64_t i, double& ratio, std::int64_t& counted) {
    if (next[i] == i + 1) return;
    double* r = rec + rec_width * i;
    const double* r1 = rec + rec_width * (i + 1);
    double m = 0, c[3] = {0, 0, 0}, e = 0, e2 = 0;
    double l[3] = {r1[LO], r1[LO + 1], r1[LO + 2]}, h[3] = {r1[HI], r1[HI + 1], r1[HI + 2]};
    for (std::int64_t ch = i + 1; ch < next[i]; ch = next[ch]) {
      const double* rc = rec + rec_width * ch;
      m += rc[MASS];
      e = std::max(e, rc[EPS]);
      e2 += rc[MASS] * rc[EPS2];
      for (int a = 0; a < 3; ++a) {
        c[a] += rc[MASS] * rc[CX + a];
        l[a] = std::min(l[a], rc[LO + a]);
        h[a] = std::max(h[a], rc[HI + a]);
      }
    }
    for (int a = 0; a < 3; ++a) c[a] /= m;
    double q[6] = {0, 0, 0, 0, 0, 0};
    for (std::int64_t ch = i + 1; ch < next[i]; ch = next[ch]) {
      const double* rc = rec + rec_width * ch;
      const double x = rc[CX] - c[0], y = rc[CY] - c[1], z = rc[CZ] - c[2];
      const double mc = rc[MASS];
      const double* qc = quad + 6 * ch;
      q[0] += qc[0] + mc * x * x;
      q[1] += qc[1] + mc * y * y;
      q[2] += qc[2] + mc * z * z;
      q[3] += qc[3] + mc * x * y;
      q[4] += qc[4] + mc * x * z;
      q[5] += qc[5] + mc * y * z;
    }
    r[MASS] = m;
    r[EPS] = e;
    r[EPS2] = e2 / m;
    for (int a = 0; a < 3; ++a) {
      r[CX + a] = c[a];
      r[LO + a] = l[a];
      r[HI + a] = h[a];
    }
    for (int a = 0; a < 6; ++a) quad[6 * i + a] = q[a];
    finish(i, ratio, counted);
  };
  // Subtrees of <= cutoff particles are swept in parallel, the nodes above
  // them afterwards.
  const std::int64_t n_src = n_nodes ? end[0] - begin[0] : 0;
  const std::int64_t cutoff = std::max<std::int64_t>(4096, n_src / (16 * nt));
  std::vector<std::int64_t> tasks, top;
  for (std::int64_t i = 0; i < n_nodes;) {
    if (end[i] - begin[i] <= cutoff || next[i] == i + 1) {
      tasks.push_back(i);
      i = next[i];
    } else {
      top.push_back(i);
      ++i;
    }
  }
#pragma omp parallel for num_threads(nt) schedule(dynamic, 1) reduction(+ : ratio, counted) if (n_nodes >= min_parallel_nodes)
  for (std::size_t k = 0; k < tasks.size(); ++k)
    for (std::int64_t i = next[tasks[k]] - 1; i >= tasks[k]; --i) combine(i, ratio, counted);
  for (auto it = top.rbegin(); it != top.rend(); ++it) combine(*it, ratio, counted);
  return counted ? ratio / static_cast<double>(counted) : 1.0;
}

std::int64_t groups(std::int64_t n_nodes, const std::int64_t* begin, const std::int64_t* end,
                    const std::int64_t* next, std::int64_t group_size, std::int64_t* offset,
                    std::int64_t* node, std::int64_t* group_of) {
  std::int64_t g = 0, i = 0;
  while (i < n_nodes) {
    if (end[i] - begin[i] <= group_size || next[i] == i + 1) {
      offset[g] = begin[i];
      node[g] = i;
      for (std::int64_t k = begin[i]; k < end[i]; ++k) group_of[k] = g;
      ++g;
      i = next[i];
    } else {
      ++i;
    }
  }
  offset[g] = n_nodes > 0 ? end[0] : 0;
  return g;
}

Counts walk(const Params& p, const Nodes& nd, const Sources& s, const Targets& t, double* acc,
            double* pot) {
  const int nt = thread_count(p.threads);
  const bool plummer = p.softening == Softening::plummer;
  const bool simd = p.simd && plummer && cpu_has_avx512();
  std::int64_t npp = 0, npn = 0;
#pragma omp parallel num_threads(nt) reduction(+ : npp, npn) if (t.m >= min_parallel_targets)
  {
#if defined(TREE_HAVE_AVX512)
    // flush float32 denormals in the mixed-precision kernel (see there);
    // restored before the thread returns to Python.
    const unsigned csr = _mm_getcsr();
    if (simd && p.single_far) _mm_setcsr(csr | 0x8040);
#endif
    Lists L;
#pragma omp for schedule(dynamic, 1)
    for (std::int64_t g = 0; g < t.n_groups; ++g) {
      const std::int64_t g0 = t.offset[g], g1 = t.offset[g + 1];
      if (g1 <= g0) continue;
      double glo[3], ghi[3], geps = 0;
      if (t.group_node) {
        const double* r = nd.rec + rec_width * t.group_node[g];
        geps = r[EPS];
        for (int a = 0; a < 3; ++a) {
          glo[a] = r[LO + a];
          ghi[a] = r[HI + a];
        }
      } else {
        for (int a = 0; a < 3; ++a) glo[a] = ghi[a] = t.pos[3 * g0 + a];
        for (std::int64_t k = g0; k < g1; ++k) {
          geps = std::max(geps, t.eps[k]);
          for (int a = 0; a < 3; ++a) {
            glo[a] = std::min(glo[a], t.pos[3 * k + a]);
            ghi[a] = std::max(ghi[a], t.pos[3 * k + a]);
          }
        }
      }
      L.start(simd && p.single_far, glo, ghi, nd.rec[MASS], std::max(nd.rec[EPS], geps));
      std::int64_t i = 0;
      while (i < nd.n) {
        const double* r = nd.rec + rec_width * i;
        const double d2 = point_box2(r + CX, glo, ghi);
        bool use = d2 > r[OPEN2];
        if (use) {
          const double bb = box_box2(r + LO, r + HI, glo, ghi);
          use = plummer ? bb > 0 : bb > sq(2.8 * std::max(geps, r[EPS]));
        }
        if (use) {
          L.accept(i, d2);
          i = nd.next[i];
        } else if (nd.next[i] == i + 1) {
          L.leaves.push_back(i);
          i = nd.next[i];
        } else {
          ++i;
        }
      }
      L.fill(nd, s, p.quadrupole);
      for (std::int64_t k = g0; k < g1; k += 2) {
        const int nk = k + 1 < g1 ? 2 : 1;  // targets in this pass
        double out[2][4] = {{0, 0, 0, 0}, {0, 0, 0, 0}};
        const double* xi[2] = {t.pos + 3 * k, t.pos + 3 * (k + nk - 1)};
        const double ei[2] = {t.eps[k], t.eps[k + nk - 1]};
        double* o[2] = {out[0], out[1]};
#if defined(TREE_HAVE_AVX512)
        if (simd) {
          if (nk == 2) {
            nodes_avx512<2>(L, xi, ei, o);
            nodes_avx512_single<2>(L, xi, ei, o);
          } else {
            nodes_avx512<1>(L, xi, ei, o);
            nodes_avx512_single<1>(L, xi, ei, o);
          }
        }
#endif
        for (int q = 0; q < nk; ++q) {
          const std::int64_t self = t.self ? t.self[k + q] : -1;
#if defined(TREE_HAVE_AVX512)
          if (simd) {
            particles_avx512(L, xi[q], ei[q], self, out[q]);
          } else
#endif
          {
            nodes_scalar(L, xi[q], ei[q], plummer, out[q]);
            particles_scalar(L, xi[q], ei[q], self, plummer, out[q]);
          }
          for (int a = 0; a < 3; ++a) acc[3 * (k + q) + a] = p.G * out[q][a];
          pot[k + q] = p.G * out[q][3];
          npn += static_cast<std::int64_t>(L.nn + L.nf);
          npp += static_cast<std::int64_t>(L.np) - (self >= 0 ? 1 : 0);
        }
      }
    }
#if defined(TREE_HAVE_AVX512)
    _mm_setcsr(csr);
#endif
  }
  return Counts{npp, npn};
}

}  // namespace tree_gravity
