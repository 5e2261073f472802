// Measured double-precision FMA throughput of this machine (for the benchmark's
// "fraction of peak" column). Pure function, no Python types.
#pragma once
#include <cstdint>

namespace peak {
// Runs `iterations` rounds of 16 independent 8-wide FMA chains (AVX-512 when the
// CPU has it, else 4-wide AVX2 or scalar FMAs) on each of `threads` threads and
// returns the number of floating-point operations done (2 per FMA lane).
double fma_flops(std::int64_t iterations, int threads, int& vector_width);
}  // namespace peak
