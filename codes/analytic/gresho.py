"""The Gresho-Chan vortex: an exact steady solution of the Euler equations (Gresho & Chan 1990; Springel 2010).

A rotating disk of uniform density rho = 1 whose centrifugal force is balanced
by its pressure gradient, dP/dr = rho v_phi^2 / r. In the form of Springel
(2010, MNRAS 401, 791, sec. 8.4) the azimuthal velocity is

    v_phi = 5 r         (r < 0.2),   2 - 5 r   (0.2 <= r < 0.4),   0   (r >= 0.4)

and the pressure

    P = 5 + 12.5 r^2                                  (r < 0.2)
    P = 9 + 12.5 r^2 - 20 r + 4 ln(5 r)               (0.2 <= r < 0.4)
    P = 3 + 4 ln 2                                    (r >= 0.4)

(P is continuous, 5.5 at r = 0.2 and 3 + 4 ln 2 at r = 0.4). The solution is
the initial state at every time: any change of a code's profile is its error.
"""

from __future__ import annotations

import numpy as np

__all__ = ["gresho_velocity", "gresho_pressure", "GRESHO_RHO"]

GRESHO_RHO = 1.0


def gresho_velocity(r) -> np.ndarray:
    """The azimuthal speed v_phi(r) (Springel 2010, sec. 8.4)."""
    r = np.asarray(r, dtype=np.float64)
    return np.where(r < 0.2, 5.0 * r, np.where(r < 0.4, 2.0 - 5.0 * r, 0.0))


def gresho_pressure(r) -> np.ndarray:
    """The pressure P(r) in equilibrium with v_phi at rho = 1 (Springel 2010, sec. 8.4)."""
    r = np.asarray(r, dtype=np.float64)
    mid = 9.0 + 12.5 * r**2 - 20.0 * r + 4.0 * np.log(np.clip(5.0 * r, 1.0, 2.0))
    return np.where(r < 0.2, 5.0 + 12.5 * r**2, np.where(r < 0.4, mid, 3.0 + 4.0 * np.log(2.0)))
