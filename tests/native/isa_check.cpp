// Stand-alone kernel check for cross-compiled instruction sets (run under
// qemu-user; tests/native/isa_check.sh builds it): every set this CPU can run
// against the scalar set on random problems. Double kernels must give the
// scalar bits; the mixed kernels must stay within the bounds of
// tests/tolerances.toml [simd] (direct) and [tree] mixed_rel (nodes).
// Prints one line per set and check; exits 1 on any failure.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "codes/kernels.hpp"

namespace {

struct Problem {
  std::int64_t n;
  std::vector<double> x, y, z, m, eps, pos, e2, sxx, syy, szz, sxy, sxz, syz, tr;
  std::vector<std::int64_t> idx, self;
  explicit Problem(std::int64_t n_) : n(n_) {
    std::mt19937_64 g(5);
    std::normal_distribution<double> nd;
    std::uniform_real_distribution<double> ud(0.5, 1.5);
    for (std::int64_t j = 0; j < n; ++j) {
      x.push_back(nd(g));
      y.push_back(nd(g));
      z.push_back(nd(g));
      m.push_back(ud(g) / static_cast<double>(n));
      eps.push_back(0.01 * ud(g));
      idx.push_back(j);
      self.push_back(j);
      pos.insert(pos.end(), {x.back(), y.back(), z.back()});
      // node-like second moments: positive diagonal, small off-diagonal
      const double s = 1e-4 * m.back();
      sxx.push_back(s * ud(g));
      syy.push_back(s * ud(g));
      szz.push_back(s * ud(g));
      sxy.push_back(0.1 * s * nd(g));
      sxz.push_back(0.1 * s * nd(g));
      syz.push_back(0.1 * s * nd(g));
      tr.push_back(sxx.back() + syy.back() + szz.back());
      e2.push_back(eps.back() * eps.back());
    }
  }
  codes::PointList points() const {
    return {n, x.data(), y.data(), z.data(), m.data(), eps.data(), idx.data()};
  }
  codes::NodeList nodes(std::int64_t first, std::int64_t count) const {
    return {count,         x.data() + first,   y.data() + first,   z.data() + first,   m.data() + first,
            e2.data() + first, sxx.data() + first, syy.data() + first, szz.data() + first, sxy.data() + first,
            sxz.data() + first, syz.data() + first, tr.data() + first};
  }
};

// Targets: the first nt points (self terms included in point sums).
std::vector<double> run_points(const codes::Table& k, const Problem& p, std::int64_t nt, bool mixed, bool spline) {
  std::vector<double> out(4 * static_cast<std::size_t>(nt), 0.0);
  const codes::TargetBlock t{nt, p.pos.data(), p.eps.data(), p.self.data(), out.data()};
  if (mixed) {
    codes::Frame f;
    f.scale_l = 3.0;
    f.scale_m = 1.0;
    k.points_mixed(f, p.points(), t);
  } else {
    k.points_double(spline ? codes::Soft::spline : codes::Soft::plummer, p.points(), t);
  }
  return out;
}

// Nodes: sources 0..n/2 far from targets shifted by +10 in x (each a target of the other half).
std::vector<double> run_nodes(const codes::Table& k, const Problem& p, std::int64_t nt, bool mixed) {
  std::vector<double> tpos(p.pos.begin(), p.pos.begin() + 3 * nt);
  for (std::int64_t i = 0; i < nt; ++i) tpos[3 * i] += 10.0;
  std::vector<std::int64_t> none(static_cast<std::size_t>(nt), -1);
  std::vector<double> out(4 * static_cast<std::size_t>(nt), 0.0);
  const codes::TargetBlock t{nt, tpos.data(), p.eps.data(), none.data(), out.data()};
  if (mixed) {
    codes::Frame f;
    f.centre[0] = 10.0;
    f.scale_l = 1.0;
    f.scale_m = 1.0;
    k.nodes_mixed(true, f, p.nodes(0, p.n), t);
  } else {
    k.nodes_double(true, p.nodes(0, p.n), t);
  }
  return out;
}

// max over targets of |a - b| / |b| (acceleration rows) and of the potential.
double max_rel(const std::vector<double>& a, const std::vector<double>& b) {
  double e = 0;
  for (std::size_t i = 0; i < b.size() / 4; ++i) {
    double d2 = 0, n2 = 0;
    for (int c = 0; c < 3; ++c) {
      d2 += (a[4 * i + c] - b[4 * i + c]) * (a[4 * i + c] - b[4 * i + c]);
      n2 += b[4 * i + c] * b[4 * i + c];
    }
    e = std::max(e, std::sqrt(d2 / n2));
    e = std::max(e, std::fabs(a[4 * i + 3] / b[4 * i + 3] - 1.0));
  }
  return e;
}

}  // namespace

int main() {
  const Problem p(1500);
  const std::int64_t nt = 301;  // not a multiple of any lane count: short passes
  const codes::Table* sets[4];
  const int n = codes::usable(sets, 4);
  const codes::Table& ref = *codes::find("scalar");
  int failed = 0;
  auto report = [&](const char* isa, const char* what, bool ok, double value) {
    std::printf("%-7s %-34s %s (%.3g)\n", isa, what, ok ? "ok" : "FAILED", value);
    failed += ok ? 0 : 1;
  };
  const auto pd = run_points(ref, p, nt, false, false), ps = run_points(ref, p, nt, false, true),
             nd = run_nodes(ref, p, nt, false);
  for (int s = 0; s < n; ++s) {
    const codes::Table& k = *sets[s];
    report(k.name, "points double plummer == scalar", run_points(k, p, nt, false, false) == pd, 0);
    report(k.name, "points double spline == scalar", run_points(k, p, nt, false, true) == ps, 0);
    report(k.name, "nodes double == scalar", run_nodes(k, p, nt, false) == nd, 0);
    const double ep = max_rel(run_points(k, p, nt, true, false), pd);
    report(k.name, "points mixed vs double < 1e-5", ep < 1e-5, ep);
    const double en = max_rel(run_nodes(k, p, nt, true), nd);
    report(k.name, "nodes mixed vs double < 3e-5", en < 3e-5, en);
  }
  std::printf("%d set(s) checked: %s; %d failure(s)\n", n, codes::active_reason().c_str(), failed);
  return failed ? 1 : 0;
}
