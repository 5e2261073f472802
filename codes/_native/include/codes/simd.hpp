// The small vector layer the per-ISA kernels are written on. Included only by
// the kernel sources that CMakeLists.txt compiles once per instruction set
// (gravity_double.cpp, gravity_mixed.cpp, sph.cpp); CODES_ISA names the set:
//   scalar  baseline x86-64 (or any CPU): 1 lane, the reference path
//   avx2    x86-64-v3 (AVX2 + FMA)
//   avx512  x86-64-v4 (AVX-512 F/BW/DQ/VL)
//   neon    AArch64 Advanced SIMD
// Everything here lives in namespace codes::CODES_ISA, so one process links
// all the sets side by side (the dispatcher, dispatch.cpp, picks one).
//
// Kernels are written on GCC/Clang vector types: vd (lanes_d doubles) and
// vf (lanes_f floats), one register each. Lanes hold targets, so every
// lane's sum runs in the scalar loop's order; with -ffp-contract=off (the
// double sources) every set gives the scalar path's bits. The one hand
// intrinsic per set is the float reciprocal square root estimate
// (rsqrt_estimate); vsqrt is written lane by lane and GCC emits the
// vector square root for it.
#pragma once
#include <cmath>
#include <cstdint>

#if !defined(CODES_ISA)
#error "CODES_ISA must name the instruction set (set by CMakeLists.txt)"
#endif

#define CODES_ISA_SCALAR 1
#define CODES_ISA_AVX2 2
#define CODES_ISA_AVX512 3
#define CODES_ISA_NEON 4

#if CODES_ISA_ID == CODES_ISA_AVX2 || CODES_ISA_ID == CODES_ISA_AVX512
#include <immintrin.h>
#elif CODES_ISA_ID == CODES_ISA_NEON
#include <arm_neon.h>
#endif

namespace codes {
namespace CODES_ISA {

#if CODES_ISA_ID == CODES_ISA_AVX512
constexpr int lanes_f = 16, lanes_d = 8;  // zmm
#elif CODES_ISA_ID == CODES_ISA_AVX2
constexpr int lanes_f = 8, lanes_d = 4;   // ymm
#elif CODES_ISA_ID == CODES_ISA_NEON
constexpr int lanes_f = 4, lanes_d = 2;   // q registers
#else
constexpr int lanes_f = 1, lanes_d = 1;
#endif

typedef float vf __attribute__((vector_size(4 * lanes_f)));
typedef double vd __attribute__((vector_size(8 * lanes_d)));
typedef std::int64_t vl __attribute__((vector_size(8 * lanes_d)));  // masks of vd comparisons
typedef double vdf __attribute__((vector_size(8 * lanes_f)));        // lanes_f doubles: float sums widened

inline vd vsqrt(vd x) {
  vd r;
  for (int k = 0; k < lanes_d; ++k) r[k] = std::sqrt(x[k]);
  return r;
}

// 1/sqrt(x) to at least 11 bits; callers refine with one Newton-Raphson step
// y (3 - x y^2) / 2 to ~22 bits (the Phantom-GRAPE approach, Tanikawa et al.
// 2013, NewA 19, 74, sec. 3, with the Newton step they leave out).
inline vf rsqrt_estimate(vf x) {
#if CODES_ISA_ID == CODES_ISA_AVX512
  return (vf)_mm512_rsqrt14_ps((__m512)x);  // 14 bits
#elif CODES_ISA_ID == CODES_ISA_AVX2
  return (vf)_mm256_rsqrt_ps((__m256)x);  // 11.5 bits
#elif CODES_ISA_ID == CODES_ISA_NEON
  const float32x4_t y = vrsqrteq_f32((float32x4_t)x);             // 8 bits
  return (vf)vmulq_f32(y, vrsqrtsq_f32(vmulq_f32((float32x4_t)x, y), y));  // + one step: 16
#else
  vf y;
  y[0] = 1.0f / std::sqrt(x[0]);
  return y;
#endif
}

inline vf rsqrt(vf x) {
  const vf y = rsqrt_estimate(x);
  return (0.5f * y) * (3.0f - x * y * y);
}

inline vf broadcast(float x) { return vf{} + x; }
inline vd broadcast(double x) { return vd{} + x; }

}  // namespace CODES_ISA
}  // namespace codes
