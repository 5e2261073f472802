"""The Evrard density profile at t = 0.8 converging with N to the independent 1D solution (issue 14).

docs/results/evrard_profile.py: the scene's FAST run to exactly t = 0.8, the
mean |dlog10 rho| over log bins in 0.03 < r < 0.8 and the signed offset of
the core (r < 0.07) against codes/reference/lagrangian1d.py (4000 shells,
no code shared with SPH or the tree). The issue: the error must fall with N
(N ~ 3e4 and ~2.5e5), and the core must not be 0.2 dex low at the larger N.
Both are slow (N = 31103: tens of minutes on the 2-core VM; N = 258135: hours).
"""

import importlib.util
from pathlib import Path

import pytest
from helpers import tol

from codes.reference import evrard_shells

_SCRIPT = Path(__file__).parents[2] / "docs" / "results" / "evrard_profile.py"
_spec = importlib.util.spec_from_file_location("evrard_profile", _SCRIPT)
evrard_profile = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(evrard_profile)


@pytest.fixture(scope="module")
def reference():
    return evrard_shells(evrard_profile.SHELLS).evolve(evrard_profile.T)


@pytest.mark.slow
def test_profile_error_falls_from_n_5616_to_31103(reference):
    small, large = evrard_profile.measure(5000, reference), evrard_profile.measure(30000, reference)
    assert large["profile_error"] < small["profile_error"] / tol("evrard_profile.fall")
    assert large["core_offset"] > small["core_offset"]  # the core is less low with more particles


@pytest.mark.slow
def test_profile_error_falls_to_n_258135_and_the_core_is_not_0_2_dex_low(reference):
    mid, large = evrard_profile.measure(30000, reference), evrard_profile.measure(250000, reference)
    assert large["profile_error"] < mid["profile_error"] / tol("evrard_profile.fall")
    assert large["core_offset"] > tol("evrard_profile.core_offset_min")
