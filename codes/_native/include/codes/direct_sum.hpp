// Direct O(N*M) summation of softened Newtonian gravity: the oracle kernel.
// Pure functions over flat, C-contiguous float64 arrays; no Python types here.
#pragma once
#include <cstdint>

namespace direct {

// One softening law for every code (docs/conventions.md).
enum class Softening : int {
  // phi = -G m / sqrt(r^2 + eps^2)  (Plummer 1911; rebound's `softening`)
  plummer = 0,
  // GADGET-2 cubic-spline kernel, Springel, Yoshida & White 2001 eq. (A1) and
  // Springel 2005 eq. (4): compact, exactly Newtonian for r >= h = 2.8 eps,
  // phi(0) = -G m / eps as for Plummer.
  spline = 1,
};

// "double": exact pair arithmetic, the same bits on every instruction set (the
// oracle). "mixed": float32 pairs, double sums (gravity_mixed.cpp; Plummer
// only, spline runs double).
enum class Precision : int { double_ = 0, mixed = 1 };

struct Params {
  double G = 1.0;
  double eps = 0.0;                       // softening length (code units)
  Softening softening = Softening::plummer;
  int threads = 0;                        // 0: OpenMP's default
  bool simd = true;                       // false: the scalar set, whatever the CPU has
  Precision precision = Precision::double_;
};

// acc[i] = sum_j G m_j (x_j - x_i) f(r_ij) and pot[i] = sum_j G m_j phi(r_ij)
// for the M targets tpos (M,3) against the N sources spos (N,3) with masses
// smass (N). self_index[i] is the source index of target i (its own term is
// skipped) or -1 when the target is not a source. acc is (M,3), pot is (M,).
void accelerations(const Params& p, std::int64_t M, const double* tpos,
                   const std::int64_t* self_index, std::int64_t N,
                   const double* spos, const double* smass, double* acc,
                   double* pot);

// Floating-point operations counted per Plummer pair in accelerations(), each
// operation counted once (sqrt and divide as one flop each, no weighting):
// 3 sub (dx), 6 for r^2 + eps^2 (3 mul, 3 add), 2 for 1/sqrt, 3 mul for m/r^3,
// 6 for the acceleration (3 mul, 3 add), 1 add for the potential = 21.
constexpr int flops_per_pair = 21;

}  // namespace direct
