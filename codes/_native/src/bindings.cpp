// The only file that knows Python. Shapes, dtypes and contiguity are enforced
// by nanobind's ndarray signatures (a mismatch raises TypeError naming the
// argument); values (finite, positive) are checked in Python before the call.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <cstdint>
#include <optional>
#include <stdexcept>

#include <nanobind/stl/optional.h>
#include <utility>
#include <vector>

#include "codes/direct_sum.hpp"
#include "codes/octree.hpp"
#include "codes/peak.hpp"

#if defined(CODES_HAVE_OPENMP)
#include <omp.h>
#endif

namespace nb = nanobind;

using Vec3 = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using Vec = nb::ndarray<const double, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using Idx = nb::ndarray<const std::int64_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using Out3 = nb::ndarray<double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using Out = nb::ndarray<double, nb::shape<-1>, nb::c_contig, nb::device::cpu>;

static void direct_accelerations(Vec3 tpos, std::optional<Idx> self_index, Vec3 spos,
                                 Vec smass, Out3 acc, Out pot, double G, double eps,
                                 int softening, int threads, bool simd) {
  const auto M = static_cast<std::int64_t>(tpos.shape(0));
  const auto N = static_cast<std::int64_t>(spos.shape(0));
  if (static_cast<std::int64_t>(smass.shape(0)) != N)
    throw std::invalid_argument("smass must have one entry per source position");
  if (static_cast<std::int64_t>(acc.shape(0)) != M || static_cast<std::int64_t>(pot.shape(0)) != M)
    throw std::invalid_argument("acc and pot must have one row per target");
  if (self_index && static_cast<std::int64_t>(self_index->shape(0)) != M)
    throw std::invalid_argument("self_index must have one entry per target");
  if (softening != 0 && softening != 1)
    throw std::invalid_argument("softening must be 0 (plummer) or 1 (spline)");
  direct::Params p;
  p.G = G;
  p.eps = eps;
  p.softening = static_cast<direct::Softening>(softening);
  p.threads = threads;
  p.simd = simd;
  const std::int64_t* self = self_index ? self_index->data() : nullptr;
  nb::gil_scoped_release release;
  direct::accelerations(p, M, tpos.data(), self, N, spos.data(), smass.data(),
                        acc.data(), pot.data());
}

static nb::tuple fma_flops(std::int64_t iterations, int threads) {
  int width = 0;
  double flops;
  {
    nb::gil_scoped_release release;
    flops = peak::fma_flops(iterations, threads, width);
  }
  return nb::make_tuple(flops, width);
}

// Hand a std::vector to NumPy without a copy: the array owns the vector.
template <typename T>
static nb::ndarray<nb::numpy, T> to_numpy(std::vector<T>&& v, std::size_t cols = 1) {
  auto* owned = new std::vector<T>(std::move(v));
  nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  const std::size_t rows = owned->size() / cols;
  if (cols == 1) return nb::ndarray<nb::numpy, T>(owned->data(), {rows}, owner);
  return nb::ndarray<nb::numpy, T>(owned->data(), {rows, cols}, owner);
}

static nb::dict octree_build(Vec3 pos, int leaf_size, int threads) {
  octree::Tree t;
  {
    nb::gil_scoped_release release;
    octree::build(static_cast<std::int64_t>(pos.shape(0)), pos.data(), leaf_size, threads, t);
  }
  nb::dict d;
  d["order"] = to_numpy(std::move(t.order));
  d["keys"] = to_numpy(std::move(t.keys));
  d["begin"] = to_numpy(std::move(t.begin));
  d["end"] = to_numpy(std::move(t.end));
  d["next"] = to_numpy(std::move(t.next));
  d["center"] = to_numpy(std::move(t.center), 3);
  d["half"] = to_numpy(std::move(t.half));
  d["depth"] = to_numpy(std::move(t.depth));
  d["box_min"] = nb::make_tuple(t.box_min[0], t.box_min[1], t.box_min[2]);
  d["box_size"] = t.box_size;
  return d;
}

static void octree_bounds(Idx begin, Idx end, Idx next, Vec3 pos_sorted, Out3 lo, Out3 hi, int threads) {
  const auto n = static_cast<std::int64_t>(begin.shape(0));
  if (static_cast<std::int64_t>(end.shape(0)) != n || static_cast<std::int64_t>(next.shape(0)) != n ||
      static_cast<std::int64_t>(lo.shape(0)) != n || static_cast<std::int64_t>(hi.shape(0)) != n)
    throw std::invalid_argument("begin, end, next, lo, hi must have one row per node");
  nb::gil_scoped_release release;
  octree::node_bounds(n, begin.data(), end.data(), next.data(), pos_sorted.data(), lo.data(), hi.data(), threads);
}

static int max_threads() {
#if defined(CODES_HAVE_OPENMP)
  return omp_get_max_threads();
#else
  return 1;
#endif
}

NB_MODULE(_core, m) {
  m.doc() = "Compiled kernels of the codes package (pure functions over flat float64 arrays).";
  m.attr("__version__") = CODES_VERSION;
#if defined(CODES_HAVE_OPENMP)
  m.attr("openmp") = true;
#else
  m.attr("openmp") = false;
#endif
  m.attr("direct_flops_per_pair") = direct::flops_per_pair;
  // noconvert: a float32 or strided array is refused (TypeError), never silently
  // copied; for the outputs a copy would mean results written into a temporary.
  m.def("direct_accelerations", &direct_accelerations, nb::arg("tpos").noconvert(),
        nb::arg("self_index").none().noconvert(), nb::arg("spos").noconvert(),
        nb::arg("smass").noconvert(), nb::arg("acc").noconvert(), nb::arg("pot").noconvert(),
        nb::arg("G"), nb::arg("eps"), nb::arg("softening"),
        nb::arg("threads"), nb::arg("simd"),
        "Softened direct-summation accelerations and potentials (writes acc, pot).");
  m.def("simd_available", &direct::simd_available,
        "True when the AVX-512 direct-summation kernel runs on this CPU.");
  m.def("fma_flops", &fma_flops, nb::arg("iterations"), nb::arg("threads"),
        "Run an FMA throughput loop; returns (flops done, vector width in doubles).");
  m.def("octree_build", &octree_build, nb::arg("pos").noconvert(), nb::arg("leaf_size"), nb::arg("threads"),
        "Morton-ordered octree of points (N,3): dict of flat node arrays (see octree.hpp).");
  m.def("octree_bounds", &octree_bounds, nb::arg("begin").noconvert(), nb::arg("end").noconvert(),
        nb::arg("next").noconvert(), nb::arg("pos_sorted").noconvert(), nb::arg("lo").noconvert(),
        nb::arg("hi").noconvert(), nb::arg("threads"),
        "Bounding box of each node's particles (writes lo, hi).");
  m.def("max_threads", &max_threads, "OpenMP's default thread count (1 without OpenMP).");
}
