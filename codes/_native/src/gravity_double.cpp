// Double-precision gravity kernels (kernels.hpp), compiled once per
// instruction set with -ffp-contract=off (CMakeLists.txt). Targets sit in
// lanes_d vector lanes, sources are read one at a time: each target's sums
// run in source order with the operations of the scalar loop, so every set
// returns the scalar path's bits (the oracle, tests/native/test_isa_agreement.py).
#include "codes/common.hpp"
#include "codes/kernels.hpp"
#include "codes/simd.hpp"
#include "isa_kernels.hpp"

#include <algorithm>
#include <cmath>

namespace codes {
namespace CODES_ISA {
namespace {

constexpr int NL = lanes_d;

// Point sources: a = sum_j m_j f(r) (x_j - x_i), phi = sum_j m_j w(r) with
// Plummer f = (r^2 + e^2)^(-3/2), w = -(r^2 + e^2)^(-1/2) (Plummer 1911) or
// the GADGET-2 spline (common.hpp); e = max(eps_i, eps_j).
template <Soft S>
void points_block(const PointList& s, const TargetBlock& t, std::int64_t k0) {
  double X[NL], Y[NL], Z[NL], E[NL], AX[NL], AY[NL], AZ[NL], PH[NL];
  std::int64_t SELF[NL];
  for (int k = 0; k < NL; ++k) {
    const std::int64_t i = std::min<std::int64_t>(k0 + k, t.nt - 1);  // a short block repeats its last target
    X[k] = t.pos[3 * i];
    Y[k] = t.pos[3 * i + 1];
    Z[k] = t.pos[3 * i + 2];
    E[k] = t.eps[i];
    SELF[k] = t.self[i];
    AX[k] = AY[k] = AZ[k] = PH[k] = 0;
  }
  for (std::int64_t j = 0; j < s.n; ++j) {
    const double xj = s.x[j], yj = s.y[j], zj = s.z[j], mj = s.m[j];
    const double ej = s.eps[j];
    const std::int64_t id = s.idx[j];
#pragma omp simd
    for (int k = 0; k < NL; ++k) {
      const double dx = xj - X[k], dy = yj - Y[k], dz = zj - Z[k];
      const double e = std::max(E[k], ej);
      const bool self = id == SELF[k];
      // the self term is computed at r = 1 with zero mass: a finite 0 added
      const double r2 = self ? 1.0 : dx * dx + dy * dy + dz * dz;
      const double m = self ? 0.0 : mj;
      double f, w;
      if constexpr (S == Soft::plummer) {
        const double rinv = 1.0 / std::sqrt(r2 + e * e);
        f = rinv * rinv * rinv;
        w = -rinv;
      } else {
        spline_fw(r2, 2.8 * e, f, w);
      }
      const double mf = m * f;
      AX[k] += mf * dx;
      AY[k] += mf * dy;
      AZ[k] += mf * dz;
      PH[k] += m * w;
    }
  }
  for (int k = 0; k < NL && k0 + k < t.nt; ++k) {
    double* o = t.out + 4 * (k0 + k);
    o[0] += AX[k];
    o[1] += AY[k];
    o[2] += AZ[k];
    o[3] += PH[k];
  }
}

}  // namespace

void points_double(Soft soft, const PointList& s, const TargetBlock& t) {
  for (std::int64_t k0 = 0; k0 < t.nt; k0 += NL) {
    if (soft == Soft::plummer)
      points_block<Soft::plummer>(s, t, k0);
    else
      points_block<Soft::spline>(s, t, k0);
  }
}

// Node sources: the quadrupole expansion of tree_gravity.hpp,
//   phi = -M g1 + 1/2 tr(S) g3 - 3/2 (d.S.d) g5,
//   a   = d (-M g3 + 3/2 tr(S) g5 - 15/2 (d.S.d) g7) + 3 g5 S.d,
// d = x_i - c, g_k = (d^2 + e^2)^(-k/2), e^2 = max(eps_i^2, <eps_j^2>) (Plummer) or 0.
void nodes_double(bool plummer, const NodeList& s, const TargetBlock& t) {
  for (std::int64_t k0 = 0; k0 < t.nt; k0 += NL) {
    double X[NL], Y[NL], Z[NL], E2[NL], AX[NL], AY[NL], AZ[NL], PH[NL];
    for (int k = 0; k < NL; ++k) {
      const std::int64_t i = std::min<std::int64_t>(k0 + k, t.nt - 1);
      X[k] = t.pos[3 * i];
      Y[k] = t.pos[3 * i + 1];
      Z[k] = t.pos[3 * i + 2];
      const double ei = t.eps[i];
      E2[k] = ei * ei;
      AX[k] = AY[k] = AZ[k] = PH[k] = 0;
    }
    for (std::int64_t j = 0; j < s.n; ++j) {
      const double nx = s.x[j], ny = s.y[j], nz = s.z[j], nm = s.m[j], ne2 = s.e2[j];
      const double sxx = s.sxx[j], syy = s.syy[j], szz = s.szz[j], sxy = s.sxy[j], sxz = s.sxz[j],
                   syz = s.syz[j], tr = s.tr[j];
#pragma omp simd
      for (int k = 0; k < NL; ++k) {
        const double dx = X[k] - nx, dy = Y[k] - ny, dz = Z[k] - nz;
        const double e2 = plummer ? std::max(E2[k], ne2) : 0.0;
        const double r2 = dx * dx + dy * dy + dz * dz + e2;
        const double g1 = 1.0 / std::sqrt(r2);
        const double g2 = g1 * g1;
        const double g3 = g1 * g2, g5 = g3 * g2, g7 = g5 * g2;
        const double sdx = sxx * dx + sxy * dy + sxz * dz;
        const double sdy = sxy * dx + syy * dy + syz * dz;
        const double sdz = sxz * dx + syz * dy + szz * dz;
        const double dsd = dx * sdx + dy * sdy + dz * sdz;
        const double radial = -nm * g3 + 1.5 * tr * g5 - 7.5 * dsd * g7;
        AX[k] += radial * dx + 3.0 * g5 * sdx;
        AY[k] += radial * dy + 3.0 * g5 * sdy;
        AZ[k] += radial * dz + 3.0 * g5 * sdz;
        PH[k] += -nm * g1 + 0.5 * tr * g3 - 1.5 * dsd * g5;
      }
    }
    for (int k = 0; k < NL && k0 + k < t.nt; ++k) {
      double* o = t.out + 4 * (k0 + k);
      o[0] += AX[k];
      o[1] += AY[k];
      o[2] += AZ[k];
      o[3] += PH[k];
    }
  }
}

}  // namespace CODES_ISA
}  // namespace codes
