"""Benchmark peers: other people's codes, timed beside ours on the same problem.

Peers are never dependencies. Each adapter imports its peer inside the call, so
importing this module never fails; :func:`available` says which peers are
installed, and calling the adapter of a missing one raises
``ModuleNotFoundError`` naming it.

What is compared (G = 1 throughout):

``pytreegrav`` (numba Barnes-Hut octree, Grudic & Guszejnov)
    full self-gravity, acceleration and potential, monopole or quadrupole,
    threaded with numba. Softening: the GADGET-2 M4 cubic spline with compact
    support ``h`` (Newtonian beyond r = h), the same law as
    ``codes.gravity.direct`` with ``softening="spline"``; ``eps`` here is the
    project's Plummer-equivalent length and pytreegrav gets ``h = 2.8 eps``.
    Opening: a node of side ``s`` is accepted when ``r > s/theta + delta``
    (``delta``: its centre-of-mass offset; grouped walks use the nearest
    distance to the target group's box), stricter than rebound's at one theta.
``rebound`` (Rein & Liu 2012) tree gravity
    serial (the PyPI build has no OpenMP), **monopole only** (built without
    ``QUADRUPOLE``), Plummer softening ``1/(r^2+eps^2)^(3/2)``; a node of width
    ``w`` is opened when ``w > theta r`` (``r`` to its centre of mass). The
    tree is built inside every acceleration update, so its time is included.
``pysph`` (Ramachandran et al.) GasDScheme
    one SPH density + force evaluation: summation density with Newton-Raphson
    h iteration (h = k (m/rho)^(1/3), grad-h "omega" terms), ideal-gas EOS,
    and Price-Monaghan accelerations and du/dt with signal-velocity viscosity,
    on a periodic lattice with the M4 cubic spline (support 2h).
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["PYSPH_UNAVAILABLE_REASON", "SPLINE_H_PER_EPS", "available", "isolated", "pysph_density_force_step",
           "pytreegrav_field", "rebound_tree_field"]

PEERS = ("pytreegrav", "rebound", "pysph")

SPLINE_H_PER_EPS = 2.8
"""Support radius of the GADGET-2 spline per Plummer-equivalent eps (phi(0) = -m/eps for both)."""


def _installed(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):  # a parent that fails to import; sys.modules[name] = None
        return False


PYSPH_UNAVAILABLE_REASON: str | None = (
    None if _installed("pysph") else
    "pysph is not installed (PyPI: `pip install --pre pysph`; 1.0b2 builds against numpy 2 and Cython 3, "
    "and needs a C++ compiler at run time for its generated kernels)")


def available() -> dict[str, str | None]:
    """Peer name -> installed version, or None where it is not installed."""
    out: dict[str, str | None] = {}
    for name in PEERS:
        if not _installed(name):
            out[name] = None
            continue
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:  # importable but without metadata
            out[name] = "unknown"
    return out


def _need(name: str):
    if not _installed(name):
        raise ModuleNotFoundError(f"benchmark peer {name!r} is not installed", name=name)
    return importlib.import_module(name)


def _arrays(pos, mass) -> tuple[np.ndarray, np.ndarray]:
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    mass = np.ascontiguousarray(mass, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3 or mass.shape != (len(pos),):
        raise ValueError(f"need pos (N, 3) and mass (N,), got {pos.shape} and {mass.shape}")
    return pos, mass


# pytreegrav ----------------------------------------------------------------------
_PTG_WARM: set[tuple] = set()


def _pytreegrav_eval(ptg, pos, mass, h, theta, parallel, quadrupole, potential):
    if hasattr(ptg, "Field"):  # >= 1.5: one tree build, accel and potential from one walk
        f = ptg.Field(pos, mass, h, G=1.0, theta=theta, quadrupole=quadrupole, parallel=parallel)
        out = f.evaluate(accel=True, potential=potential)
        return out["accel"], out.get("potential")
    kw = {"theta": theta, "parallel": parallel, "quadrupole": quadrupole, "method": "tree"}
    acc, tree = ptg.Accel(pos, mass, h, return_tree=True, **kw)
    return acc, (ptg.Potential(pos, mass, h, tree=tree, **kw) if potential else None)


def pytreegrav_field(pos, mass, eps: float, theta: float, threads: int = 2, quadrupole: bool = True,
                     potential: bool = True) -> tuple[np.ndarray, np.ndarray | None, float]:
    """pytreegrav's full self-gravity of ``pos``/``mass``: (acc (N,3), pot (N,) or None, seconds).

    Softening is pytreegrav's own, the GADGET-2 M4 cubic spline of compact
    support ``h = 2.8 eps`` (``SPLINE_H_PER_EPS``): exactly Newtonian for
    r >= h, phi(0) = -m/eps; pairs use max(h_i, h_j). ``eps`` is therefore the
    project's Plummer-equivalent length, so this is the force law of
    ``codes.gravity.direct.direct_field(..., eps, softening="spline")``.

    ``threads`` > 1 runs numba's parallel walk on that many threads
    (``numba.set_num_threads``, capped at NUMBA_NUM_THREADS); 1 runs the serial
    walk. The seconds cover the tree build and the walk(s) only: a warm-up call
    on 2,000 particles with the same flags runs first (once per process and
    flag set), so numba's JIT compile time is excluded.
    """
    ptg = _need("pytreegrav")
    import numba

    pos, mass = _arrays(pos, mass)
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    parallel = threads > 1
    key = (parallel, bool(quadrupole), bool(potential))
    if key not in _PTG_WARM:
        rng = np.random.default_rng(1)
        w = rng.normal(size=(2000, 3))
        _pytreegrav_eval(ptg, w, np.full(2000, 1 / 2000), np.full(2000, 0.01), theta, *key)
        _PTG_WARM.add(key)
    h = np.full(len(mass), SPLINE_H_PER_EPS * float(eps))
    t0 = time.perf_counter()
    acc, pot = _pytreegrav_eval(ptg, pos, mass, h, theta, *key)
    return acc, pot, time.perf_counter() - t0


# rebound -------------------------------------------------------------------------
def rebound_tree_field(pos, mass, eps: float, theta: float) -> tuple[np.ndarray, float]:
    """rebound's tree-gravity accelerations at its own particles: (acc (N,3), seconds).

    Plummer softening (rebound's ``softening = eps``), opening angle ``theta``
    (``opening_angle2 = theta**2``), monopole cells, one thread. The particles
    are shifted to the centre of their bounding box and put in a single root
    box just enclosing them (rebound 5 keeps ``root_size``/``N_root_*`` as plain
    fields; ``configure_box`` is gone). They are added through the C
    ``reb_simulation_add`` (about 20x faster than ``sim.add`` in a loop) and
    filled through views of rebound's particle memory; none of that is timed.
    The seconds cover one ``reb_simulation_update_acceleration``: boundary
    check, tree build, cell moments and the walk, no integrator step.
    """
    rebound = _need("rebound")
    import ctypes

    from codes.gravity.rebound_code import particle_views

    pos, mass = _arrays(pos, mass)
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    x = pos - 0.5 * (lo + hi)
    sim = rebound.Simulation()
    sim.G, sim.gravity, sim.integrator = 1.0, "tree", "leapfrog"
    sim.softening, sim.opening_angle2 = float(eps), float(theta) ** 2
    sim.N_root_x = sim.N_root_y = sim.N_root_z = 1
    sim.root_size = float((hi - lo).max()) * (1 + 1e-9) + 1e-300
    blank, add, ref = rebound.Particle(), rebound.clibrebound.reb_simulation_add, ctypes.byref(sim)
    for _ in range(len(mass)):
        add(ref, blank)
    v = particle_views(sim)
    v["position"][...] = x
    v["mass"][...] = mass
    t0 = time.perf_counter()
    rebound.clibrebound.reb_simulation_update_acceleration(ref)
    seconds = time.perf_counter() - t0
    sim.process_messages()  # raises RuntimeError on a rebound error (e.g. a particle outside the box)
    return np.array(v["acceleration"]), seconds


# pysph ---------------------------------------------------------------------------
def pysph_density_force_step(n_side: int = 46, positions=None, box: float = 1.0, kernel_factor: float = 1.2,
                             gamma: float = 5.0 / 3.0, jitter: float = 0.05, threads: int = 2,
                             seed: int = 0) -> tuple[float, float]:
    """Seconds for one PySPH GasDScheme density + force evaluation, and the mean neighbour count.

    The gas (unit density, uniform ``e``, at rest) fills a periodic cube of side
    ``box``: ``positions`` (N, 3) in [0, box), or an ``n_side``^3 lattice
    displaced by up to ``jitter`` spacings. h = ``kernel_factor`` (m/rho)^(1/3)
    (1.2, PySPH's usual value, gives (32 pi/3) 1.2^3 = 57.9 neighbours within
    the M4 support 2h); the returned count is measured, self included, on 256
    particles after the evaluation. Scheme: ``GasDScheme(adaptive_h_scheme=
    "mpm", alpha1=1, alpha2=0, beta=2)``: grad-h summation density iterated to
    PySPH's tolerance 1e-3, ideal-gas EOS, accelerations and du/dt with
    Monaghan viscosity, no artificial conduction. ``threads`` > 1 compiles the
    kernels with OpenMP and runs that many threads.

    PySPH generates and compiles its kernels on first use; that, the NNPS
    build and a warm-up evaluation come before the clock. Before the timed
    evaluation the integrator's per-stage reset is reproduced (h0 = h,
    converged = 0, omega = 1), so the h iteration runs as in a step; the
    seconds cover the neighbour-list update and the evaluation.
    """
    if PYSPH_UNAVAILABLE_REASON is not None:
        raise ModuleNotFoundError(PYSPH_UNAVAILABLE_REASON, name="pysph")
    from compyle.config import get_config
    from pysph.base.kernels import CubicSpline
    from pysph.base.nnps import DomainManager
    from pysph.base.utils import get_particle_array
    from pysph.sph.scheme import GasDScheme
    from pysph.tools.sph_evaluator import SPHEvaluator

    rng = np.random.default_rng(seed)
    if positions is None:
        dx = box / n_side
        g = (np.arange(n_side) + 0.5) * dx
        x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
        x = (x + rng.uniform(-0.5, 0.5, x.shape) * jitter * dx) % box
    else:
        x = np.asarray(positions, dtype=np.float64) % box
    n = len(x)
    m = np.full(n, box**3 / n)  # rho = 1
    h = np.full(n, kernel_factor * (box**3 / n) ** (1 / 3))
    e = np.full(n, 1.0)
    fluid = get_particle_array(name="fluid", x=x[:, 0], y=x[:, 1], z=x[:, 2], m=m, h=h, rho=np.ones(n), e=e,
                               p=(gamma - 1) * e, cs=np.sqrt(gamma * (gamma - 1) * e))
    scheme = GasDScheme(fluids=["fluid"], solids=[], dim=3, gamma=gamma, kernel_factor=kernel_factor,
                        alpha1=1.0, alpha2=0.0, beta=2.0, adaptive_h_scheme="mpm", has_ghosts=True)
    scheme.setup_properties([fluid])
    fluid.alpha1[:], fluid.alpha2[:] = 1.0, 0.0

    get_config().use_openmp = threads > 1
    if threads > 1:
        from pysph.base.omp_threads import set_number_of_threads
        set_number_of_threads(int(threads))
    domain = DomainManager(xmin=0, xmax=box, ymin=0, ymax=box, zmin=0, zmax=box,
                           periodic_in_x=True, periodic_in_y=True, periodic_in_z=True)
    ev = SPHEvaluator([fluid], scheme.get_equations(), dim=3, kernel=CubicSpline(dim=3), domain_manager=domain)

    def reset():
        fluid.h0[:] = fluid.h
        fluid.converged[:] = 0
        fluid.omega[:] = 1.0

    reset()
    ev.update()
    ev.evaluate()  # warm-up: converges h from the initial guess
    reset()
    t0 = time.perf_counter()
    ev.update()
    ev.evaluate()
    seconds = time.perf_counter() - t0

    real = fluid.tag == 0
    xs, hs = np.stack([fluid.x, fluid.y, fluid.z], -1)[real], fluid.h[real]
    counts = []
    for i in rng.choice(len(xs), min(256, len(xs)), replace=False):
        d = xs - xs[i]
        d -= box * np.round(d / box)
        counts.append(np.count_nonzero((d * d).sum(1) < (2.0 * hs[i]) ** 2))
    return seconds, float(np.mean(counts))


# isolation -----------------------------------------------------------------------
def isolated(name: str, *arrays, **kwargs) -> tuple:
    """Run adapter ``name`` (e.g. "pytreegrav_field") in a fresh Python process.

    A peer's threading runtime (numba's OpenMP layer keeps its threads
    spinning after each parallel region) must not share a process with our
    OpenMP kernels, or whichever runs second is timed on a contended machine.
    Arrays go through a temporary .npz file; the adapter's tuple comes back
    with None kept as None.
    """
    with tempfile.TemporaryDirectory() as d:
        inp, out = Path(d) / "in.npz", Path(d) / "out.npz"
        np.savez(inp, *[np.asarray(a) for a in arrays])
        subprocess.run([sys.executable, "-m", "bridge.bench.peers", name, str(inp), str(out), json.dumps(kwargs)],
                       check=True)
        with np.load(out) as r:
            n = int(r["n"])
            return tuple(None if f"none{i}" in r.files else (r[f"r{i}"][()] if r[f"r{i}"].ndim == 0 else r[f"r{i}"])
                         for i in range(n))


def _main(argv) -> None:
    name, inp, out, kwargs = argv
    if name not in ("pytreegrav_field", "rebound_tree_field", "pysph_density_force_step"):
        raise SystemExit(f"unknown adapter {name!r}")
    with np.load(inp) as a:
        args = [a[f"arr_{i}"] for i in range(len(a.files))]
    res = globals()[name](*args, **json.loads(kwargs))
    payload = {"n": np.array(len(res))}
    for i, v in enumerate(res):
        payload[f"none{i}" if v is None else f"r{i}"] = np.array(0) if v is None else np.asarray(v)
    np.savez(out, **payload)


if __name__ == "__main__":
    _main(sys.argv[1:])
