"""The Sedov-Taylor blast under FAST with self-gravity off, against the similarity solution.

"Off": the gravity code's softening is 1e3 box sizes, so its field is ~1e-9
of anything (G M / eps^2) and every gravity step is dt_max; FAST then only
sub-cycles the hydro code on its own block steps inside each gravity step.
Stresses: the hydro levels of a blast (2^2 apart here) under FAST's ceilings
and ladder. What would break: FAST changing the hydro integration when it
should not (the run must be the SPH code's own to ~1e-9), or the blast off
the exact radius (codes/analytic/sedov.py, xi0 = 1.15166).
"""

import numpy as np
from helpers import tol

from bridge.fast import FAST
from bridge.scenes.sedov import blast, measure
from codes.analytic import sedov
from codes.gravity import TreeGravity


def test_sedov_under_fast_without_gravity_is_the_hydro_codes_own_run_and_matches_the_solution(measured):
    sol = sedov(5 / 3)
    alone, centre, e0 = blast(16)
    code, _, _ = blast(16)
    f = FAST(TreeGravity(epsilon=1e3, theta=0.5), [code], dt_max=0.01)
    f.evolve(0.1)
    assert np.all(f.level == 0) and code.levels.max() >= 2
    dr, _, de = measure(code, centre, e0, 0.1, sol)
    assert abs(dr) < tol("sph.sedov_radius_small") and de < tol("sph.sedov_energy")
    measure(alone, centre, e0, 0.1, sol)
    scale = np.abs(alone.particles.raw("position") - centre).max()
    measured(radius_error=dr, energy_error=de,
             position_difference_to_sph_alone=np.abs(code.particles.raw("position") - alone.particles.raw("position")).max()
             / scale)
    assert np.abs(code.particles.raw("position") - alone.particles.raw("position")).max() < tol("stiff.sedov_fast_vs_sph") * scale
