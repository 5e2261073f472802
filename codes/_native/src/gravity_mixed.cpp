// Mixed-precision gravity kernels (kernels.hpp), compiled once per
// instruction set with FMA contraction on. The Phantom-GRAPE scheme
// (Tanikawa et al. 2013, NewA 19, 74, sec. 3): pair arithmetic in float32
// with 1/sqrt from the hardware estimate plus one Newton step (simd.hpp),
// 2 lanes_f targets in lanes, sums in float over blocks of `block` sources
// and in double across blocks. Coordinates are taken relative to the
// frame's centre (the target group's) in double before the cast, and scaled
// by its length and mass units (the float maxima of an absolute-coordinate
// kernel come from targets near the centre of mass, where the force
// cancels). Particle coordinates are split into float hi + lo parts and
// dx = (hi_j - hi_i) + (lo_j - lo_i): the hi difference of close particles is
// exact (Sterbenz), so dx keeps float's relative precision even for pairs
// much closer than the frame size (a single-float dx loses it, and a pair
// at r << eps then carries an error ~1e-7 L / eps of its force). Node
// terms need no split: they are used only beyond L / 16 (tree_gravity.cpp).
// Error vs double: tests/native/test_isa_agreement.py.
#include "codes/kernels.hpp"
#include "codes/simd.hpp"
#include "isa_kernels.hpp"

#include <algorithm>
#include <cstdint>
#include <vector>

namespace codes {
namespace CODES_ISA {
namespace {

constexpr int NV = 2;          // target vectors per pass: independent chains for the FMA ports
constexpr int TB = NV * lanes_f;  // targets per pass
constexpr int block = 64;      // sources per float partial sum

// d = hi + lo in float (|lo| <= 2^-24 |hi|).
inline void split(double d, float& hi, float& lo) {
  hi = static_cast<float>(d);
  lo = static_cast<float>(d - static_cast<double>(hi));
}

struct Acc {  // double sums of one pass
  vdf ax[NV], ay[NV], az[NV], ph[NV];
};

// Targets k0 .. k0 + TB (a short pass repeats its last target) in the frame.
struct Lanes {
  vf x[NV], y[NV], z[NV], e[NV];
  vf xl[NV], yl[NV], zl[NV];  // lo parts: (x - centre) / L = x + xl
  std::int64_t self[TB];
  std::int64_t self_lo, self_hi;  // range of the pass's self indices (lo > hi: none)
  Lanes(const Frame& f, const TargetBlock& t, std::int64_t k0) {
    const double il = 1.0 / f.scale_l;
    self_lo = INT64_MAX;
    self_hi = -1;
    for (int k = 0; k < TB; ++k) {
      const std::int64_t i = std::min<std::int64_t>(k0 + k, t.nt - 1);
      const int v = k / lanes_f, l = k % lanes_f;
      split((t.pos[3 * i] - f.centre[0]) * il, x[v][l], xl[v][l]);
      split((t.pos[3 * i + 1] - f.centre[1]) * il, y[v][l], yl[v][l]);
      split((t.pos[3 * i + 2] - f.centre[2]) * il, z[v][l], zl[v][l]);
      e[v][l] = static_cast<float>(t.eps[i] * il);
      self[k] = t.self[i];
      if (self[k] >= 0) {
        self_lo = std::min(self_lo, self[k]);
        self_hi = std::max(self_hi, self[k]);
      }
    }
  }
};

void store(const Frame& f, const TargetBlock& t, std::int64_t k0, const Acc& a) {
  // back to code units: a = M / L^2 a', phi = M / L phi'
  const double il = 1.0 / f.scale_l, sa = f.scale_m * il * il, sp = f.scale_m * il;
  for (int k = 0; k < TB && k0 + k < t.nt; ++k) {
    const int v = k / lanes_f, l = k % lanes_f;
    double* o = t.out + 4 * (k0 + k);
    o[0] += sa * a.ax[v][l];
    o[1] += sa * a.ay[v][l];
    o[2] += sa * a.az[v][l];
    o[3] += sp * a.ph[v][l];
  }
}

// Plummer point sources, softening max(eps_i, eps_j).
void points_pass(const Frame& f, const PointList& s, const TargetBlock& t, std::int64_t k0) {
  const Lanes T(f, t, k0);
  Acc A{};
  const double il = 1.0 / f.scale_l, im = 1.0 / f.scale_m;
  float bx[block], by[block], bz[block], bxl[block], byl[block], bzl[block], bm[block], be[block];
  for (std::int64_t j0 = 0; j0 < s.n; j0 += block) {
    const int nb = static_cast<int>(std::min<std::int64_t>(block, s.n - j0));
    bool has_self = false;
    for (int b = 0; b < nb; ++b) {
      const std::int64_t j = j0 + b;
      split((s.x[j] - f.centre[0]) * il, bx[b], bxl[b]);
      split((s.y[j] - f.centre[1]) * il, by[b], byl[b]);
      split((s.z[j] - f.centre[2]) * il, bz[b], bzl[b]);
      bm[b] = static_cast<float>(s.m[j] * im);
      be[b] = static_cast<float>(s.eps[j] * il);
      const std::int64_t id = s.idx[j];
      has_self |= id >= T.self_lo && id <= T.self_hi;
    }
    vf ax[NV] = {}, ay[NV] = {}, az[NV] = {}, ph[NV] = {};
    for (int b = 0; b < nb; ++b) {
      vf keep[NV];  // 1 where the pair is not a target's self term
      if (has_self) {
        const std::int64_t id = s.idx[j0 + b];
        for (int k = 0; k < TB; ++k) keep[k / lanes_f][k % lanes_f] = T.self[k] == id ? 0.0f : 1.0f;
      }
      for (int v = 0; v < NV; ++v) {
        const vf dx = (bx[b] - T.x[v]) + (bxl[b] - T.xl[v]);
        const vf dy = (by[b] - T.y[v]) + (byl[b] - T.yl[v]);
        const vf dz = (bz[b] - T.z[v]) + (bzl[b] - T.zl[v]);
        const vf e = T.e[v] > be[b] ? T.e[v] : broadcast(be[b]);
        vf r2 = e * e + dx * dx + dy * dy + dz * dz;
        vf m = broadcast(bm[b]);
        if (has_self) {  // r = 1, m = 0 for the self term: a finite zero
          r2 = keep[v] > 0.0f ? r2 : broadcast(1.0f);
          m *= keep[v];
        }
        const vf g1 = rsqrt(r2);
        const vf mr = m * g1, mr3 = mr * g1 * g1;
        ax[v] += mr3 * dx;
        ay[v] += mr3 * dy;
        az[v] += mr3 * dz;
        ph[v] -= mr;
      }
    }
    for (int v = 0; v < NV; ++v) {
      A.ax[v] += __builtin_convertvector(ax[v], vdf);
      A.ay[v] += __builtin_convertvector(ay[v], vdf);
      A.az[v] += __builtin_convertvector(az[v], vdf);
      A.ph[v] += __builtin_convertvector(ph[v], vdf);
    }
  }
  store(f, t, k0, A);
}

// Node sources in the frame, float32 structure of arrays, converted once
// per call (all passes reuse them): x, y, z, m, e2, sxx, syy, szz, sxy, sxz, syz, tr.
struct FloatNodes {
  std::vector<float> c[12];
  std::int64_t n = 0;
  void fill(bool plummer, const Frame& f, const NodeList& s) {
    n = s.n;
    const double il = 1.0 / f.scale_l, im = 1.0 / f.scale_m, iq = im * il * il, il2 = il * il;
    for (auto& v : c) v.resize(static_cast<std::size_t>(n));
    const double cx = f.centre[0], cy = f.centre[1], cz = f.centre[2];
    for (std::int64_t j = 0; j < n; ++j) {
      c[0][j] = static_cast<float>((s.x[j] - cx) * il);
      c[1][j] = static_cast<float>((s.y[j] - cy) * il);
      c[2][j] = static_cast<float>((s.z[j] - cz) * il);
      c[3][j] = static_cast<float>(s.m[j] * im);
      c[4][j] = plummer ? static_cast<float>(s.e2[j] * il2) : 0.0f;
    }
    const double* q[7] = {s.sxx, s.syy, s.szz, s.sxy, s.sxz, s.syz, s.tr};
    for (int k = 0; k < 7; ++k)
      for (std::int64_t j = 0; j < n; ++j) c[5 + k][j] = static_cast<float>(q[k][j] * iq);
  }
};

// The expansion of gravity_double.cpp's nodes_double in the frame
// (S' = S / (M L^2), e2' = e2 / L^2).
void nodes_pass(bool plummer, const Frame& f, const FloatNodes& s, const TargetBlock& t, std::int64_t k0) {
  const Lanes T(f, t, k0);
  vf E2[NV];
  for (int v = 0; v < NV; ++v) E2[v] = plummer ? T.e[v] * T.e[v] : vf{};
  Acc A{};
  const float* c[12];
  for (int k = 0; k < 12; ++k) c[k] = s.c[k].data();
  for (std::int64_t j0 = 0; j0 < s.n; j0 += block) {
    const std::int64_t j1 = std::min<std::int64_t>(j0 + block, s.n);
    vf ax[NV] = {}, ay[NV] = {}, az[NV] = {}, ph[NV] = {};
    for (std::int64_t j = j0; j < j1; ++j) {
      const float nx = c[0][j], ny = c[1][j], nz = c[2][j], nm = c[3][j], ne2 = c[4][j];
      const float sxx = c[5][j], syy = c[6][j], szz = c[7][j], sxy = c[8][j], sxz = c[9][j],
                  syz = c[10][j], tr = c[11][j];
      for (int v = 0; v < NV; ++v) {
        const vf dx = T.x[v] - nx, dy = T.y[v] - ny, dz = T.z[v] - nz;
        const vf e2 = E2[v] > ne2 ? E2[v] : broadcast(ne2);
        const vf r2 = e2 + dx * dx + dy * dy + dz * dz;
        const vf g1 = rsqrt(r2);
        const vf g2 = g1 * g1;
        const vf g3 = g1 * g2, g5 = g3 * g2, g7 = g5 * g2;
        const vf sdx = sxx * dx + sxy * dy + sxz * dz;
        const vf sdy = sxy * dx + syy * dy + syz * dz;
        const vf sdz = sxz * dx + syz * dy + szz * dz;
        const vf dsd = dx * sdx + dy * sdy + dz * sdz;
        const vf radial = 1.5f * tr * g5 - nm * g3 - 7.5f * dsd * g7;
        const vf t5 = 3.0f * g5;
        ax[v] += radial * dx + t5 * sdx;
        ay[v] += radial * dy + t5 * sdy;
        az[v] += radial * dz + t5 * sdz;
        ph[v] += 0.5f * tr * g3 - nm * g1 - 1.5f * dsd * g5;
      }
    }
    for (int v = 0; v < NV; ++v) {
      A.ax[v] += __builtin_convertvector(ax[v], vdf);
      A.ay[v] += __builtin_convertvector(ay[v], vdf);
      A.az[v] += __builtin_convertvector(az[v], vdf);
      A.ph[v] += __builtin_convertvector(ph[v], vdf);
    }
  }
  store(f, t, k0, A);
}

}  // namespace

void points_mixed(const Frame& f, const PointList& s, const TargetBlock& t) {
  for (std::int64_t k0 = 0; k0 < t.nt; k0 += TB) points_pass(f, s, t, k0);
}

void nodes_mixed(bool plummer, const Frame& f, const NodeList& s, const TargetBlock& t) {
  thread_local FloatNodes fs;  // one buffer per thread, reused across calls
  fs.fill(plummer, f, s);
  for (std::int64_t k0 = 0; k0 < t.nt; k0 += TB) nodes_pass(plummer, f, fs, t, k0);
}

}  // namespace CODES_ISA
}  // namespace codes
