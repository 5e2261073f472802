"""bridge/figures.py: the measures behind the Sod figure, and the command's routing."""

import numpy as np
import pytest

from bridge.__main__ import main
from bridge.figures import sod_measures
from bridge.scenes.sod import LEFT, RIGHT
from codes.analytic import riemann


def test_the_sod_measures_are_zero_on_the_exact_solution_and_see_a_blip():
    sol = riemann((LEFT[0], LEFT[2], LEFT[1]), (RIGHT[0], RIGHT[2], RIGHT[1]), 1.4)
    x = np.linspace(0.5, 1.5, 20001)
    rho, v, P = sol.sample(x, 0.2, 1.0)
    m = sod_measures(x, rho, v, P, np.full_like(x, 0.03), 0.2, 1.0)
    assert m["rho_star_R"] == pytest.approx(0.26557, abs=1e-5)  # Toro (2009) Table 4.3 test 1 (rho*_R)
    assert abs(m["plateau"]) < 1e-12 and m["velocity_noise"] < 1e-12 and m["contact_blip"] < 1e-12
    # a 10% pressure spike at the contact, 10% low density and a 3% ripple on the plateau are read back
    P2 = np.where(np.abs(x - m["x_contact"]) < 0.05, 1.1 * sol.p_star, P)  # wider than a bin (1/32)
    plateau = (x > m["x_contact"] + (m["x_shock"] - m["x_contact"]) / 3) & \
              (x < m["x_shock"] - (m["x_shock"] - m["x_contact"]) / 3)
    rho2 = np.where(plateau, 0.9 * rho, rho)
    v2 = np.where(plateau, v * (1 + 0.03 * np.sqrt(2) * np.sin(2000 * x)), v)
    m2 = sod_measures(x, rho2, v2, P2, np.full_like(x, 0.03), 0.2, 1.0)
    assert m2["contact_blip"] == pytest.approx(0.1, rel=1e-9)
    assert m2["plateau"] == pytest.approx(-0.1, rel=1e-9)
    assert m2["velocity_noise"] == pytest.approx(0.03, rel=0.02)


def test_report_and_figures_refuse_options_of_the_other_sweep(capsys):
    for argv, says in [(["report", "sod", "--n", "100"], "--n and --grid are for the FAST-against-Ind sweep"),
                       (["report", "sod", "--integrators"], "scene sod is not a FAST scene"),
                       (["report", "explosion", "--resolutions", "8,16"], "--resolutions and --variants are for"),
                       (["report", "sod", "--variants", "nonesuch"], "unknown variant(s) ['nonesuch']"),
                       (["figures", "nonesuch"], "invalid choice")]:
        with pytest.raises(SystemExit):
            main(argv)
        assert says in capsys.readouterr().err, argv
