// Octree build shared by tree gravity and SPH neighbour search.
// Pure functions over flat, C-contiguous arrays; no Python types here.
//
// Layout (GADGET-2 / Barnes-Hut "threaded" tree, Springel 2005 sec. 3.1):
// nodes are stored in depth-first pre-order, node 0 is the root. A node that
// is not a leaf has its first child at index i + 1; `next[i]` is the node that
// follows i's whole subtree (n_nodes when none), so a walk that accepts or
// skips node i jumps to next[i], one that opens it goes to i + 1. A node is a
// leaf exactly when next[i] == i + 1. Chains of single-child cells are
// collapsed, so every internal node has at least two children.
//
// Particles are sorted along the Morton (Z-order) curve (Warren & Salmon
// 1993): node i owns the sorted particles [begin[i], end[i]).
#pragma once
#include <cstdint>
#include <vector>

namespace octree {

// Bits per dimension of the Morton key: 3 * 21 = 63 bits.
constexpr int key_bits = 21;

struct Tree {
  std::vector<std::int64_t> order;   // sorted slot k holds particle order[k]
  std::vector<std::uint64_t> keys;   // Morton key of sorted slot k
  std::vector<std::int64_t> begin, end, next;
  std::vector<double> center;        // 3 per node: geometric cell centre
  std::vector<double> half;          // half side of the cubic cell
  std::vector<std::int32_t> depth;   // cell level (root 0)
  double box_min[3] = {0, 0, 0};     // root cube [box_min, box_min + box_size)
  double box_size = 1;
};

// Build the tree of n points pos (n,3). A node with <= leaf_size particles,
// or at depth key_bits (identical keys), is a leaf. threads <= 0: OpenMP's
// default. Positions must be finite (checked by the caller).
void build(std::int64_t n, const double* pos, int leaf_size, int threads, Tree& out);

// Axis-aligned bounding box of each node's particles, from the sorted
// positions pos_sorted (n,3): lo, hi are (n_nodes,3). Leaves from their
// particles, internal nodes as the union of their children.
void node_bounds(std::int64_t n_nodes, const std::int64_t* begin,
                 const std::int64_t* end, const std::int64_t* next,
                 const double* pos_sorted, double* lo, double* hi, int threads);

// dst[k] = src[order[k]] for rows of `width` doubles (the sorted copy of a
// per-particle array), OpenMP over rows.
void gather(std::int64_t n, const std::int64_t* order, const double* src, int width, double* dst,
            int threads);

}  // namespace octree
