// Locally essential tree export (codes/parallel/tree.py; NumPy twin: export_walk there).
#pragma once

#include <cstdint>

namespace let_export {

// The nodes the serial group walk (tree_gravity.cpp walk) visits for any of
// n_boxes boxes (rows lo[3], hi[3], eps_max), and the leaves it opens: a node
// is used whole when d2(com, box) > open2 (1 + margin) and the boxes are apart
// (Plummer) or farther than (2.8 max(eps))^2 (1 + margin) (spline). visited
// and opened (one byte per node) are set, never cleared.
void walk(std::int64_t n_nodes, const std::int64_t* next, const double* rec, std::int64_t n_boxes,
          const double* boxes, bool plummer, double margin, std::uint8_t* visited, std::uint8_t* opened);

}  // namespace let_export
