cmake_minimum_required(VERSION 3.18)
project(codes_native LANGUAGES CXX)

# Portable by construction: the kernel sources (KERNEL_SOURCES) are compiled
# once per instruction set, each into its own namespace (include/codes/simd.hpp),
# and src/dispatch.cpp picks the best set the CPU has at first use (or the one
# CODES_SIMD names). No target_clones/ifunc, so it builds and runs with any
# libc and on macOS. Everything else is compiled for the baseline.
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)
find_package(OpenMP COMPONENTS CXX)

# Instruction sets by target architecture: name, id (simd.hpp), compiler flags.
set(ISA_SETS scalar)
set(ISA_ID_scalar 1)
set(ISA_FLAGS_scalar "")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  list(APPEND ISA_SETS avx2 avx512)
  set(ISA_ID_avx2 2)
  set(ISA_FLAGS_avx2 -march=x86-64-v3)
  set(ISA_ID_avx512 3)
  # 512-bit vectors (GCC otherwise prefers 256-bit code on -march=x86-64-v4)
  set(ISA_FLAGS_avx512 -march=x86-64-v4 -mprefer-vector-width=512)
  set(ISA_FLAGS_scalar -march=x86-64)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  list(APPEND ISA_SETS neon)
  set(ISA_ID_neon 4)
  set(ISA_FLAGS_neon "")
endif()

# -fno-math-errno / -fno-trapping-math: without them GCC keeps sqrt scalar and
# the branchy kernel loops unvectorised. The double kernels and SPH keep
# -ffp-contract=off, so every set gives the scalar path's bits; the mixed
# kernels contract to FMAs.
set(KERNEL_FLAGS -O3 -fno-math-errno -fno-trapping-math -fopenmp-simd)
set(KERNEL_SOURCES_EXACT src/gravity_double.cpp src/sph.cpp src/isa_table.cpp)
set(KERNEL_SOURCES_MIXED src/gravity_mixed.cpp)
set_source_files_properties(${KERNEL_SOURCES_EXACT} PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
set_source_files_properties(${KERNEL_SOURCES_MIXED} PROPERTIES COMPILE_OPTIONS -ffp-contract=fast)

nanobind_add_module(_core NB_STATIC
  src/bindings.cpp
  src/dispatch.cpp
  src/direct_sum.cpp
  src/let_export.cpp
  src/octree.cpp
  src/peak.cpp
  src/tree_gravity.cpp
)
target_include_directories(_core PRIVATE include)
# -ffp-contract=off: host loops (moments, sorting) give the same bits with and
# without FMA hardware.
target_compile_options(_core PRIVATE -O3 -ffp-contract=off)
if(OpenMP_CXX_FOUND)
  target_link_libraries(_core PRIVATE OpenMP::OpenMP_CXX)
  target_compile_definitions(_core PRIVATE CODES_HAVE_OPENMP=1)
endif()

# The baseline set must be linked first: inline functions and templates that
# several objects share (std::vector members, common.hpp) keep the first
# object's copy (COMDAT), which must run on every CPU.
foreach(isa IN LISTS ISA_SETS)
  add_library(kernels_${isa} OBJECT ${KERNEL_SOURCES_EXACT} ${KERNEL_SOURCES_MIXED})
  target_include_directories(kernels_${isa} PRIVATE include src)
  set_target_properties(kernels_${isa} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_compile_definitions(kernels_${isa} PRIVATE CODES_ISA=${isa} CODES_ISA_ID=${ISA_ID_${isa}})
  target_compile_options(kernels_${isa} PRIVATE ${KERNEL_FLAGS} ${ISA_FLAGS_${isa}} -Wno-psabi)
  if(OpenMP_CXX_FOUND)
    target_link_libraries(kernels_${isa} PRIVATE OpenMP::OpenMP_CXX)
    target_compile_definitions(kernels_${isa} PRIVATE CODES_HAVE_OPENMP=1)
  endif()
  target_link_libraries(_core PRIVATE kernels_${isa})
  string(TOUPPER ${isa} ISA_UP)
  target_compile_definitions(_core PRIVATE CODES_HAVE_ISA_${ISA_UP}=1)
endforeach()
target_compile_definitions(_core PRIVATE CODES_VERSION="${SKBUILD_PROJECT_VERSION}")

install(TARGETS _core LIBRARY DESTINATION codes/_native)
