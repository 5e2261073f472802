"""The Saitoh & Makino (2009) limiter and the prompt response (Durier & Dalla Vecchia 2012).

A blast injected mid-step into the kernel of one particle of cold gas whose
particles all sit on long steps: with limiter + prompt response energy is
conserved to the issue's 1%; without them it is not (the test runs both).
"""

import numpy as np
import pytest
from helpers import tol

from codes.hydro import SPH, kernel
from codes.ic import lattice


def blast_mid_step(limiter, prompt, n=16, t_end=0.05):
    p = lattice((n, n, n), 1.0 / n, u=1e-4)
    code = SPH(timestep=0.01, box=(1.0, 1.0, 1.0), limiter=limiter, prompt_response=prompt)
    code.particles.add_particles(p)
    code.evolve_model(0.005)  # halfway through everybody's step of 0.01
    assert not code.synchronised.any()
    e0 = code.kinetic() + code.thermal()
    x = code.particles.raw("position")
    c = int(np.argmin(np.linalg.norm(x - 0.5, axis=1)))
    H = 2.0 * code.particles.raw("h")[c]
    r = np.linalg.norm(x - x[c], axis=1)
    group = np.flatnonzero(r < H)
    w = kernel("cubic", r[group], H)[0]
    m = code.particles.raw("mass")[group]
    code.inject_energy(group, w / np.sum(m * w))  # E = 1, kernel-weighted
    assert code.injected_energy == pytest.approx(1.0, rel=1e-14)
    try:
        code.evolve_model(t_end)
    except ValueError as err:  # a run that goes bad stops with a clear error
        return np.inf, code, err
    e = code.kinetic() + code.thermal()
    return abs(e - e0 - code.injected_energy) / code.injected_energy, code, None


def test_limiter_and_prompt_response_conserve_energy_and_without_them_not():
    err_on, code, _ = blast_mid_step(True, True)
    assert err_on < tol("sph.limiter_on")
    assert code.levels.max() >= 3  # the blast really ran on short steps
    err_off, _, _ = blast_mid_step(False, False)
    assert err_off > tol("sph.limiter_off")


def test_limiter_keeps_neighbour_steps_within_factor_4():
    code = blast_mid_step(True, True, t_end=0.0075)[1]
    L = code.parameters.max_level
    code._predict(code._origin + code._T * code._tick)
    x = code._pos_s[code._slot]
    H = code._H_s[code._slot]
    lev = code.levels
    for i in np.argsort(lev)[-20:]:  # the shortest steps
        d = x - x[i]
        d -= np.round(d)
        inside = np.linalg.norm(d, axis=1) < H[i]
        assert np.all(lev[inside] >= lev[i] - code.parameters.limiter_levels)
    assert L >= lev.max()
