cmake_minimum_required(VERSION 3.18)
project(codes_native LANGUAGES CXX)

# Portable by default: the AVX-512 direct-summation kernel is compiled with a
# function-level target attribute and chosen at run time (cpu dispatch), so a
# wheel built here runs on any x86-64. CODES_NATIVE_ARCH=ON adds -march=native
# for the rest of the code (never for wheels you distribute).
option(CODES_NATIVE_ARCH "compile everything with -march=native" OFF)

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

nanobind_add_module(_core NB_STATIC
  src/bindings.cpp
  src/direct_sum.cpp
  src/octree.cpp
  src/peak.cpp
  src/tree_gravity.cpp
  src/sph.cpp
)
target_include_directories(_core PRIVATE include)
# -ffp-contract=off: the scalar loops give the same bits with and without FMA
# hardware (explicit FMAs in the SIMD kernel are written out by hand).
target_compile_options(_core PRIVATE -O3 -ffp-contract=off)
if(CODES_NATIVE_ARCH)
  target_compile_options(_core PRIVATE -march=native)
endif()
if(OpenMP_CXX_FOUND)
  target_link_libraries(_core PRIVATE OpenMP::OpenMP_CXX)
  target_compile_definitions(_core PRIVATE CODES_HAVE_OPENMP=1)
endif()
target_compile_definitions(_core PRIVATE CODES_VERSION="${SKBUILD_PROJECT_VERSION}")

install(TARGETS _core LIBRARY DESTINATION codes/_native)
