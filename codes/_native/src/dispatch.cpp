// Run-time choice of the instruction set (kernels.hpp). Compiled for the
// baseline only. CPU features come from __builtin_cpu_supports on x86-64
// (GCC and Clang; no ifunc or target_clones, which need glibc); AArch64
// always has NEON.
#include "codes/kernels.hpp"

#include <cstdlib>
#include <stdexcept>
#include <string>

namespace codes {

// The tables each compiled set defines (isa_table.cpp); CMakeLists.txt says which exist.
extern const Table table_scalar;
#if defined(CODES_HAVE_ISA_AVX2)
extern const Table table_avx2;
#endif
#if defined(CODES_HAVE_ISA_AVX512)
extern const Table table_avx512;
#endif
#if defined(CODES_HAVE_ISA_NEON)
extern const Table table_neon;
#endif

namespace {

struct Candidate {
  const Table* table;
  bool supported;
  const char* needs;  // what the CPU must have
};

// Compiled sets, worst first.
int candidates(Candidate* out) {
  int n = 0;
  out[n++] = {&table_scalar, true, "nothing"};
#if defined(CODES_HAVE_ISA_AVX2)
  out[n++] = {&table_avx2, __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"), "avx2 and fma"};
#endif
#if defined(CODES_HAVE_ISA_AVX512)
  // x86-64-v4: the subsets GCC may use at -march=x86-64-v4
  out[n++] = {&table_avx512,
              __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                  __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl") &&
                  __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"),
              "avx512f/bw/dq/vl"};
#endif
#if defined(CODES_HAVE_ISA_NEON)
  out[n++] = {&table_neon, true, "aarch64 (NEON is baseline)"};
#endif
  return n;
}

struct Choice {
  const Table* table;
  std::string reason;
};

Choice choose() {
  Candidate c[4];
  const int n = candidates(c);
  std::string compiled, usable;
  for (int k = 0; k < n; ++k) {
    compiled += (k ? ", " : "") + std::string(c[k].table->name);
    if (c[k].supported) usable += (usable.empty() ? "" : ", ") + std::string(c[k].table->name);
  }
  const char* env = std::getenv("CODES_SIMD");
  if (env && *env) {
    const std::string want(env);
    for (int k = 0; k < n; ++k) {
      if (want != c[k].table->name) continue;
      if (!c[k].supported)
        throw std::runtime_error("CODES_SIMD=" + want + ": this CPU lacks " + c[k].needs +
                                 " (usable here: " + usable + ")");
      return {c[k].table, "forced by CODES_SIMD=" + want + " (compiled: " + compiled + ")"};
    }
    throw std::runtime_error("CODES_SIMD=" + want + " is not an instruction set of this build (compiled: " +
                             compiled + "; unset CODES_SIMD to pick the best)");
  }
  int best = 0;
  for (int k = 0; k < n; ++k)
    if (c[k].supported) best = k;
  std::string why = "best the CPU supports of the compiled sets (" + compiled + ")";
  if (best + 1 < n) why += "; " + std::string(c[best + 1].table->name) + " needs " + c[best + 1].needs;
  return {c[best].table, why};
}

const Choice& chosen() {
  static const Choice c = choose();  // thread-safe initialisation (C++11)
  return c;
}

}  // namespace

const Table& active() { return *chosen().table; }

std::string active_reason() { return chosen().reason; }

int usable(const Table** out, int cap) {
  Candidate c[4];
  const int n = candidates(c);
  int m = 0;
  for (int k = 0; k < n && m < cap; ++k)
    if (c[k].supported) out[m++] = c[k].table;
  return m;
}

const Table* find(const std::string& name) {
  Candidate c[4];
  const int n = candidates(c);
  for (int k = 0; k < n; ++k)
    if (c[k].supported && name == c[k].table->name) return c[k].table;
  return nullptr;
}

}  // namespace codes
