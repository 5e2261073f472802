"""The 3D Evrard collapse (SPH + tree under FAST) against the independent 1D Lagrangian reference.

codes/reference/lagrangian1d.py shares no code with SPH or the tree. In the
smooth infall phase (t = 0.5, before the central shock reaches r = 0.25) SPH
must approach the reference as particles are added: the errors of the
radial-velocity profile and of the kinetic energy fall as the smoothing
length does (first order in h, h ~ N^(-1/3)). What would break it: a wrong
gravity-hydro coupling or pressure force that agrees with itself at every N.
"""

import numpy as np
import pytest
from helpers import tol

from bridge.scenes import evrard as scene
from codes.reference import evrard_shells

EDGES = np.linspace(0.25, 0.75, 11)


def _reference(t):
    ref = evrard_shells(1600).evolve(t)
    return ref.profiles(), ref.energy()


def _errors(n, t, ref_prof, ref_energy):
    system, gas, _ = scene.build("evrard", n, "fast")
    system.evolve(t)
    p = scene.profiles(gas, EDGES)
    v_ref = np.interp(p["r"], ref_prof["r"], ref_prof["v"])
    l1_v = float(np.mean(np.abs(p["vr"] - v_ref)))
    k_err = abs(system.energy()["kinetic"] / ref_energy["kinetic"] - 1)
    return l1_v, k_err


def test_sph_infall_approaches_the_1d_reference_as_h_shrinks(measured):
    prof, energy = _reference(0.5)
    (v1, k1), (v2, k2) = _errors(1000, 0.5, prof, energy), _errors(2000, 0.5, prof, energy)
    measured(n=[1000, 2000], l1_vr=[v1, v2], kinetic_error=[k1, k2])
    assert v2 < tol("evrard1d.l1_v_2000") and k2 < tol("evrard1d.kinetic_2000")
    assert v1 / v2 > tol("evrard1d.fall_2x") and k1 / k2 > tol("evrard1d.fall_2x")


@pytest.mark.slow
def test_sph_infall_approaches_the_1d_reference_at_8x_the_particles(measured):
    prof, energy = _reference(0.5)
    (v1, k1), (v8, k8) = _errors(1000, 0.5, prof, energy), _errors(8000, 0.5, prof, energy)
    measured(n=[1000, 8000], l1_vr=[v1, v8], kinetic_error=[k1, k8])
    assert v8 < tol("evrard1d.l1_v_8000") and k8 < tol("evrard1d.kinetic_8000")
    assert v1 / v8 > tol("evrard1d.fall_8x") and k1 / k8 > tol("evrard1d.fall_8x")
