"""NumPy twins of the compiled octree and tree-gravity kernels (octree.cpp, tree_gravity.cpp).

The same algorithms written plainly (Python loops over nodes, NumPy over
particles) for small N: the tests compare the C++ kernels against these to
round-off, so a change in the walk's acceptance logic, the moments or the
quadrupole formula shows up as a mismatch, not only as a larger error.
"""

from __future__ import annotations

import numpy as np

__all__ = ["KEY_BITS", "groups", "moments", "node_bounds", "octree_build", "walk"]

KEY_BITS = 21


def _spread3(v: np.ndarray) -> np.ndarray:
    out = np.zeros_like(v, dtype=np.uint64)
    for b in range(KEY_BITS):
        out |= ((v >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b)
    return out


def octree_build(pos: np.ndarray, leaf_size: int) -> dict:
    """Morton order and pre-order node arrays, as ``_core.octree_build``."""
    pos = np.asarray(pos, dtype=np.float64)
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    size = float(np.max(hi - lo))
    if not size > 0:
        size = max(1.0, abs(lo[0]) * 1e-12)
    size *= 1.0 + 1e-12
    scale = float(2**KEY_BITS) / size
    c = np.clip(np.floor((pos - lo) * scale), 0, 2**KEY_BITS - 1).astype(np.uint64)
    keys = _spread3(c[:, 0]) << np.uint64(2) | _spread3(c[:, 1]) << np.uint64(1) | _spread3(c[:, 2])
    order = np.argsort(keys, kind="stable").astype(np.int64)
    keys = keys[order]
    begin, end, nxt, depth = [], [], [], []

    def common_depth(b, e):
        x = int(keys[b]) ^ int(keys[e - 1])
        return KEY_BITS if x == 0 else KEY_BITS - 1 - (x.bit_length() - 1) // 3

    def emit(b, e):
        d = -1 if e - b <= leaf_size else common_depth(b, e)
        node = len(begin)
        begin.append(b)
        end.append(e)
        nxt.append(0)
        depth.append(common_depth(b, e) if d < 0 else d)
        if 0 <= d < KEY_BITS:
            s = 3 * (KEY_BITS - 1 - d)
            digits = (keys[b:e] >> np.uint64(s)) & np.uint64(7)
            for dig in range(8):
                idx = np.flatnonzero(digits == dig)
                if idx.size:
                    emit(b + int(idx[0]), b + int(idx[-1]) + 1)
        nxt[node] = len(begin)

    emit(0, len(pos))
    return {"order": order, "keys": keys, "begin": np.array(begin), "end": np.array(end),
            "next": np.array(nxt), "depth": np.array(depth)}


def node_bounds(begin, end, pos_sorted):
    """Bounding box of each node's particles, as ``_core.octree_bounds``."""
    lo = np.array([pos_sorted[b:e].min(axis=0) for b, e in zip(begin, end)])
    hi = np.array([pos_sorted[b:e].max(axis=0) for b, e in zip(begin, end)])
    return lo, hi


def moments(begin, end, pos, mass, eps, theta):
    """Node records (tree_gravity.hpp layout) and second moments, each node straight from its particles."""
    n = len(begin)
    rec = np.empty((n, 13))
    quad = np.empty((n, 6))
    for i, (b, e) in enumerate(zip(begin, end)):
        x, m = pos[b:e], mass[b:e]
        M = m.sum()
        c = (m[:, None] * x).sum(axis=0) / M
        d = x - c
        quad[i] = [np.sum(m * d[:, 0] * d[:, 0]), np.sum(m * d[:, 1] * d[:, 1]), np.sum(m * d[:, 2] * d[:, 2]),
                   np.sum(m * d[:, 0] * d[:, 1]), np.sum(m * d[:, 0] * d[:, 2]), np.sum(m * d[:, 1] * d[:, 2])]
        lo, hi = x.min(axis=0), x.max(axis=0)
        l = np.max(hi - lo)
        delta = np.linalg.norm(c - 0.5 * (lo + hi))
        rec[i, 0:3], rec[i, 3], rec[i, 4:7], rec[i, 8:11] = c, M, lo, hi
        rec[i, 7] = (l / theta + delta) ** 2
        rec[i, 11] = eps[b:e].max()
        rec[i, 12] = np.sum(m * eps[b:e] ** 2) / M
    return rec, quad


def groups(begin, end, nxt, group_size):
    """Target groups (offsets into the sorted particles, tree node of each), as ``_core.tree_groups``."""
    off, node, i = [], [], 0
    while i < len(begin):
        if end[i] - begin[i] <= group_size or nxt[i] == i + 1:
            off.append(begin[i])
            node.append(i)
            i = nxt[i]
        else:
            i += 1
    return np.array(off + [end[0]], dtype=np.int64), np.array(node, dtype=np.int64)


def _spline_fw(r, h):
    from .direct import _spline_fw as fw

    f, w = np.empty_like(r), np.empty_like(r)
    for hv in np.unique(h):
        sel = h == hv
        f[sel], w[sel] = fw(r[sel], float(hv))
    return f, w


def walk(begin, end, nxt, rec, quad, pos, mass, eps, tpos, teps, tself, offset, group_node=None,
         softening="plummer", quadrupole=True, G=1.0):
    """Group walk and interaction sums, as ``_core.tree_walk``; returns (acc, pot, n_pp, n_pn)."""
    acc = np.zeros((len(tpos), 3))
    pot = np.zeros(len(tpos))
    npp = npn = 0
    plummer = softening == "plummer"
    for g in range(len(offset) - 1):
        g0, g1 = offset[g], offset[g + 1]
        if group_node is None:
            glo, ghi, geps = tpos[g0:g1].min(axis=0), tpos[g0:g1].max(axis=0), teps[g0:g1].max()
        else:
            r = rec[group_node[g]]
            glo, ghi, geps = r[4:7], r[8:11], r[11]
        nodes, parts, i = [], [], 0
        while i < len(begin):
            r = rec[i]
            d2 = np.sum(np.maximum.reduce([glo - r[0:3], np.zeros(3), r[0:3] - ghi]) ** 2)
            use = d2 > r[7]
            if use:
                bb = np.sum(np.maximum.reduce([glo - r[8:11], np.zeros(3), r[4:7] - ghi]) ** 2)
                use = bb > 0 if plummer else bb > (2.8 * max(geps, r[11])) ** 2
            if use:
                nodes.append(i)
                i = nxt[i]
            elif nxt[i] == i + 1:
                parts.extend(range(begin[i], end[i]))
                i = nxt[i]
            else:
                i += 1
        nodes, parts = np.array(nodes, dtype=np.int64), np.array(parts, dtype=np.int64)
        for k in range(g0, g1):
            xi, ei = tpos[k], teps[k]
            if nodes.size:
                r = rec[nodes]
                d = xi - r[:, 0:3]
                e2 = np.maximum(ei * ei, r[:, 12]) if plummer else np.zeros(len(nodes))
                r2 = np.sum(d * d, axis=1) + e2
                g1_ = 1 / np.sqrt(r2)
                g3, g5, g7 = g1_**3, g1_**5, g1_**7
                q = quad[nodes] if quadrupole else np.zeros((len(nodes), 6))
                S = np.empty((len(nodes), 3, 3))
                S[:, 0, 0], S[:, 1, 1], S[:, 2, 2] = q[:, 0], q[:, 1], q[:, 2]
                S[:, 0, 1] = S[:, 1, 0] = q[:, 3]
                S[:, 0, 2] = S[:, 2, 0] = q[:, 4]
                S[:, 1, 2] = S[:, 2, 1] = q[:, 5]
                Sd = np.einsum("nab,nb->na", S, d)
                dsd = np.sum(d * Sd, axis=1)
                tr = q[:, 0] + q[:, 1] + q[:, 2]
                M = r[:, 3]
                radial = -M * g3 + 1.5 * tr * g5 - 7.5 * dsd * g7
                acc[k] += np.sum(radial[:, None] * d + 3 * g5[:, None] * Sd, axis=0)
                pot[k] += np.sum(-M * g1_ + 0.5 * tr * g3 - 1.5 * dsd * g5)
            js = parts[parts != (tself[k] if tself is not None else -1)]
            if js.size:
                d = pos[js] - xi
                r2 = np.sum(d * d, axis=1)
                e = np.maximum(ei, eps[js])
                if plummer:
                    rinv = 1 / np.sqrt(r2 + e * e)
                    f, w = rinv**3, -rinv
                else:
                    f, w = _spline_fw(np.sqrt(r2), 2.8 * e)
                acc[k] += np.sum((mass[js] * f)[:, None] * d, axis=0)
                pot[k] += np.sum(mass[js] * w)
            npn += len(nodes)
            npp += len(js)
    return G * acc, G * pot, npp, npn
