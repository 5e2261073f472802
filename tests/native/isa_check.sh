#!/usr/bin/env bash
# Build tests/native/isa_check.cpp with the kernel sources for every instruction set of a target
# architecture and run it (tests/native/test_isa_check.py runs both):
#   tests/native/isa_check.sh                 # this machine: scalar, avx2, avx512 (x86-64) or scalar, neon
#   tests/native/isa_check.sh aarch64         # NEON: aarch64-linux-gnu-g++, run under qemu-aarch64
# (Debian: apt-get install g++-aarch64-linux-gnu qemu-user). Same flags as codes/_native/CMakeLists.txt.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
native="$here/../../codes/_native"
arch="${1:-$(uname -m)}"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
case "$arch" in
  x86_64) cxx=g++ run=""
          sets="scalar:1:-march=x86-64 avx2:2:-march=x86-64-v3 avx512:3:-march=x86-64-v4 -mprefer-vector-width=512" ;;
  aarch64) cxx="$( [ "$(uname -m)" = aarch64 ] && echo g++ || echo aarch64-linux-gnu-g++ )"
           run="$( [ "$(uname -m)" = aarch64 ] || echo "qemu-aarch64 -L /usr/aarch64-linux-gnu" )"
           sets="scalar:1: neon:4:" ;;
  *) echo "unknown architecture $arch" >&2; exit 2 ;;
esac
flags="-std=gnu++17 -O3 -fno-math-errno -fno-trapping-math -fopenmp-simd -Wno-psabi -I$native/include -I$native/src"
objs=() defs=()
while IFS=: read -r isa id isaflags; do
  [ -n "$isa" ] || continue
  for src in gravity_double sph isa_table gravity_mixed; do
    contract=off; [ "$src" = gravity_mixed ] && contract=fast
    $cxx $flags $isaflags -ffp-contract=$contract -DCODES_ISA=$isa -DCODES_ISA_ID=$id \
      -c "$native/src/$src.cpp" -o "$out/${src}_$isa.o" &
    objs+=("$out/${src}_$isa.o")
  done
  wait
  defs+=("-DCODES_HAVE_ISA_$(echo "$isa" | tr a-z A-Z)=1")
done < <(echo "$sets" | sed 's/ \([a-z0-9]*:[0-9]:\)/\n\1/g')
$cxx $flags -ffp-contract=off "${defs[@]}" "$here/isa_check.cpp" "$native/src/dispatch.cpp" "${objs[@]}" \
  -static -o "$out/isa_check"
$run "$out/isa_check"
