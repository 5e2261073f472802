// Locally essential tree export: the serial walk's opening test for whole boxes (see let_export.hpp).
#include "codes/let_export.hpp"

#include <algorithm>

#include "codes/tree_gravity.hpp"

namespace let_export {

void walk(std::int64_t n_nodes, const std::int64_t* next, const double* rec, std::int64_t n_boxes,
          const double* boxes, bool plummer, double margin, std::uint8_t* visited, std::uint8_t* opened) {
  using namespace tree_gravity;
  for (std::int64_t b = 0; b < n_boxes; ++b) {
    const double* lo = boxes + 7 * b;
    const double* hi = lo + 3;
    const double geps = lo[6];
    std::int64_t i = 0;
    while (i < n_nodes) {
      const double* r = rec + rec_width * i;
      visited[i] = 1;
      // the same operations, in the same order, as the NumPy twin (compiled with -ffp-contract=off)
      double d[3], g[3];
      for (int a = 0; a < 3; ++a) {
        d[a] = std::max(0.0, std::max(lo[a] - r[CX + a], r[CX + a] - hi[a]));
        g[a] = std::max(0.0, std::max(r[LO + a] - hi[a], lo[a] - r[HI + a]));
      }
      const double d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
      bool use = d2 > r[OPEN2] * (1 + margin);
      if (use) {
        const double bb = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
        const double s = 2.8 * std::max(geps, r[EPS]);
        use = plummer ? bb > 0 : bb > s * s * (1 + margin);
      }
      if (use) {
        i = next[i];
      } else if (next[i] == i + 1) {
        opened[i] = 1;
        i = next[i];
      } else {
        ++i;
      }
    }
  }
}

}  // namespace let_export
