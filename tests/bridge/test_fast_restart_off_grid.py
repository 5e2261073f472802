"""A checkpoint written at an off-grid end (FAST on its rescaled last-stretch ladder) restarts bit for bit."""

import numpy as np
import pytest

from bridge.scenes import evrard, galaxy
from codes.io.checkpoint import restore, write_checkpoint


def _build(scene, integrator):
    return galaxy.build(300, integrator) if scene == "galaxy" else evrard.build("evrard", 400, integrator)


@pytest.mark.parametrize("scene,t1,t2", [("evrard", 0.123, 0.3), ("galaxy", 0.3, 0.6)])
def test_restart_after_an_off_grid_end_is_bit_identical(tmp_path, scene, t1, t2):
    a, gas_a, _ = _build(scene, "fast")
    a.evolve(t1)
    assert a._dt != a.dt_max  # on the rescaled ladder of the last stretch
    write_checkpoint(tmp_path / "c.h5", a)
    a.evolve(t2)
    b, gas_b, _ = _build(scene, "fast")
    restore(b, tmp_path / "c.h5")
    assert b.time == t1
    b.evolve(t2)
    for f in ("position", "velocity", "u", "rho"):
        assert np.array_equal(gas_a.particles.raw(f), gas_b.particles.raw(f))
