"""The locally essential tree (codes/parallel/tree.py) in one process: exact for the criterion, smaller than the tree.

Two "ranks" A and B are the two halves of a Plummer sphere, each with its
own serial tree. The walk of A's groups over [A's tree, the LET B sends for
A's group boxes] must give bit for bit the forces of the walk over
[A's tree, all of B's tree]: the LET holds every node and particle that walk
reaches. Under mpiexec the same functions run in tests/parallel/tree_checks.py.
"""

import numpy as np
import pytest

from codes.gravity import TreeGravity
from codes.gravity.octree import TreeField
from codes.ic import plummer
from codes.parallel import DistributedTreeGravity
from codes.parallel.comm import Comm
from codes.parallel.tree import export_walk, export_walk_numpy, forest_walk, group_boxes, pack_let, union_then_groups


def _halves(n=4000, seed=3, **kw):
    p = plummer(n, seed=seed)
    x, m = p.raw("position"), p.raw("mass")
    a = x[:, 0] < 0.1
    return TreeField(x[a], m[a], 0.01, **kw), TreeField(x[~a], m[~a], 0.01, **kw)


def _walk(ta, lets):
    s = np.arange(ta.n)
    return forest_walk(ta, lets, ta.pos, ta.eps, s, ta.group_offset, ta.group_node)


@pytest.mark.parametrize("softening", ["plummer", "spline"])
@pytest.mark.parametrize("kernel", ["mixed", "double"])
@pytest.mark.parametrize("theta", [0.3, 0.7])
def test_the_let_gives_the_bits_of_the_whole_remote_tree(softening, kernel, theta):
    ta, tb = _halves(theta=theta, softening=softening, kernel=kernel)
    visited, opened = export_walk(tb.next, tb.rec, group_boxes(ta.rec, ta.group_node), softening == "plummer")
    let = pack_let(tb, visited, opened)
    whole = pack_let(tb, np.ones(len(tb.next), bool), tb.next == np.arange(len(tb.next)) + 1)
    acc, pot = _walk(ta, [let])
    acc_w, pot_w = _walk(ta, [whole])
    assert np.array_equal(acc, acc_w) and np.array_equal(pot, pot_w)
    assert int(let[1]) < tb.n, "the LET sent every particle"


def test_a_far_receiver_gets_a_few_nodes_and_no_particles():
    ta, tb = _halves(theta=0.7)
    far = group_boxes(ta.rec, ta.group_node) + np.r_[1e3, 0, 0, 1e3, 0, 0, 0]  # A moved 1000 units away
    visited, opened = export_walk(tb.next, tb.rec, far, True)
    assert visited.sum() == 1 and not opened.any()  # the root alone, used whole


def test_one_rank_is_the_serial_tree_code_bit_for_bit():
    p = plummer(2000, seed=4)
    codes = [TreeGravity(epsilon=0.01, theta=0.5), DistributedTreeGravity(epsilon=0.01, theta=0.5, comm=Comm(None))]
    for c in codes:
        c.add_sources(p.raw("mass"), p.raw("position"))
    idx = np.arange(0, 2000, 7)
    for targets in (None, idx):
        a, b = (c.accelerations(targets, positions=p.raw("position") * 1.01) for c in codes)
        assert np.array_equal(a.acceleration, b.acceleration) and np.array_equal(a.potential, b.potential)
    assert codes[0].potential() == codes[1].potential()


def test_a_far_receiver_needs_one_walk_of_its_union_box_and_gets_the_whole_trees_bits():
    p = plummer(4000, seed=3)
    x, m = p.raw("position"), p.raw("mass")
    a = x[:, 0] < 0.1
    tb = TreeField(x[~a], m[~a], 0.01, theta=0.7)
    whole = pack_let(tb, np.ones(len(tb.next), bool), tb.next == np.arange(len(tb.next)) + 1)
    far = TreeField(x[a] + [40.0, 0, 0], m[a], 0.01, theta=0.7)  # A's half moved 40 units away
    visited, opened, walked = union_then_groups(tb, group_boxes(far.rec, far.group_node), True)
    assert walked == 1 and not opened.any() and visited.sum() < len(tb.next)
    assert np.array_equal(_walk(far, [pack_let(tb, visited, opened)])[0], _walk(far, [whole])[0])
    near = TreeField(x[a], m[a], 0.01, theta=0.7)  # touching halves: the walk per group box
    boxes = group_boxes(near.rec, near.group_node)
    visited, opened, walked = union_then_groups(tb, boxes, True)
    assert walked == 1 + len(boxes)
    assert np.array_equal(_walk(near, [pack_let(tb, visited, opened)])[0], _walk(near, [whole])[0])


@pytest.mark.parametrize("softening", ["plummer", "spline"])
def test_the_compiled_export_walk_equals_its_numpy_twin(softening):
    ta, tb = _halves(theta=0.5, softening=softening)
    boxes = group_boxes(ta.rec, ta.group_node)
    for b in (boxes, boxes[:1], boxes[:0]):
        got, twin = export_walk(tb.next, tb.rec, b, softening == "plummer"), \
            export_walk_numpy(tb.next, tb.rec, b, softening == "plummer")
        assert all(np.array_equal(x, y) for x, y in zip(got, twin, strict=True))
    assert got[0].sum() == 0 and export_walk(tb.next, tb.rec, boxes, True)[0].sum() > 1
