"""Bit-for-bit guard of every scene's final state at small N (issue 11's refactor must keep these).

Each case runs a scene's codes at a small size to an on-grid time and hashes the
final particle arrays (SHA-256 of their float64 bytes). A refactor that changes
only structure keeps the bits; a change that alters results on purpose (a new
rounding rule, new physics, another kernel precision) must say so in its commit
and update the hash here, with the reason.

The hashes are those of this machine's compiled core (the kernels' instruction
set enters the last bits; the thread count does not: checked with 1 and 2).
Recorded on the AVX2 development machine with the default mixed-precision tree
kernel; with every TreeField at kernel="double" (on any instruction set,
CODES_SIMD=scalar included) the hashes recorded before issue 12 reproduce.
Print the current ones with ``python tests/regression/test_state_hashes.py``.
"""

from __future__ import annotations

import hashlib
import sys

import astropy.units as u
import numpy as np
import pytest

from bridge.scenes import cluster_in_galaxy, evrard, galaxy, plummer, sedov, sod


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def _fast_state(system) -> str:
    parts = []
    for s in system.systems:
        parts += [s.positions, s.velocities]
        if "u" in s.particles.fields:
            parts += [s.particles.raw("u"), s.particles.raw("h"), s.particles.raw("rho")]
    return _digest(*parts)


def _evrard(name, integrator):
    system, gas, gravity = evrard.build(name, 400, integrator)
    system.evolve(0.75)
    return _fast_state(system)


def _galaxy(integrator):
    system, gas, gravity = galaxy.build(300, integrator)
    system.evolve(0.5)
    return _fast_state(system)


def _plummer():
    res = plummer.run(n=300, t_end=0.25, outputs=1)
    return _digest([r["dE/E"] for r in res["rows"]], res["levels"], [res["particle_steps"]])


def _sod():
    code, x0, e0 = sod.run_tube(12, 1.4, t_end=0.05)
    p = code.particles
    return _digest(p.raw("position"), p.raw("velocity"), p.raw("u"), p.raw("rho"))


def _sedov():
    code, centre, e0 = sedov.blast(12)
    code.evolve_model(0.01)
    p = code.particles
    return _digest(p.raw("position"), p.raw("velocity"), p.raw("u"), p.raw("rho"))


def _cluster():
    system, cluster, gal = cluster_in_galaxy.build(n_cluster=50, n_galaxy=100, galaxy_code="direct")
    system.evolve_model(3 * u.Myr)
    out = _digest(cluster.positions, cluster.velocities, gal.positions, gal.velocities)
    system.stop()
    return out


CASES = {
    "evrard-fast": lambda: _evrard("evrard", "fast"),
    "evrard-ind": lambda: _evrard("evrard", "ind"),
    "explosion-fast": lambda: _evrard("explosion", "fast"),
    "explosion-ind": lambda: _evrard("explosion", "ind"),
    "galaxy-fast": lambda: _galaxy("fast"),
    "galaxy-ind": lambda: _galaxy("ind"),
    "plummer": _plummer,
    "sod": _sod,
    "sedov": _sedov,
    "cluster_in_galaxy": _cluster,
}

EXPECTED = {
    "cluster_in_galaxy": "8bb43ae3dc1620a5",
    "evrard-fast": "10c69814814e7610",
    "evrard-ind": "14a958ab335c186d",
    "explosion-fast": "a50dd40e0cdd4a4d",
    "explosion-ind": "d04ca6058ba030f4",
    "galaxy-fast": "0b3a0dd40bcc8a8a",
    "galaxy-ind": "c89b5c8539245622",
    "plummer": "3786ce5669a77324",
    "sedov": "9a157898716fe6e0",
    "sod": "7966bd5c417f5474",
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_final_state_is_bit_identical_to_the_recorded_run(case):
    assert CASES[case]() == EXPECTED[case], (
        f"{case}: the final state changed bits; if on purpose, say why in the commit and update EXPECTED")


if __name__ == "__main__":
    for k in sorted(CASES if len(sys.argv) < 2 else sys.argv[1:]):
        print(f'    "{k}": "{CASES[k]()}",', flush=True)
