"""Periodic lattices and 3D periodic shock tubes for SPH (code units).

* :func:`lattice`: a simple-cubic (``sc``) or body-centred-cubic (``bcc``)
  lattice filling a periodic box [0, L) per axis, equal masses, uniform
  density and specific energy, smoothing lengths from the neighbour number.
  A perfect lattice in a periodic box is an exact equilibrium of SPH (every
  force cancels by symmetry), the static test the issue asks for.
* :func:`shock_tube`: two lattices of equal-mass particles side by side in a
  box [0, 2 L_half) x [0, Ly) x [0, Lz): the left state on [0, L_half), the
  right on [L_half, 2 L_half); the density ratio comes from the spacings. The
  box is periodic, so a second (mirrored) discontinuity sits at x = 0; compare
  with the exact solution only around x = L_half, before waves from x = 0
  arrive (``valid_region``).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..particles import Particles

__all__ = ["lattice", "shock_tube", "smoothing_guess"]


def smoothing_guess(mass, rho, n_neighbours: float = 58.0):
    """h = H/2 with (4 pi/3) H^3 rho = n_neighbours m (the code iterates from there)."""
    return 0.5 * np.cbrt(3.0 * n_neighbours * np.asarray(mass) / (4.0 * np.pi * np.asarray(rho)))


def _cells(shape, spacing, kind, offset=(0.0, 0.0, 0.0)):
    nx, ny, nz = (int(v) for v in shape)
    if min(nx, ny, nz) < 1:
        raise ParameterError(f"lattice shape must be three integers >= 1, got {shape}")
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), axis=-1).reshape(-1, 3)
    pts = (g + 0.5) * spacing
    if kind == "bcc":
        pts = np.concatenate([pts, g * spacing])
    elif kind != "sc":
        raise ParameterError(f"lattice kind must be 'sc' or 'bcc', got {kind!r}")
    return pts + np.asarray(offset)


def lattice(shape, spacing: float = None, *, box=None, rho: float = 1.0, u: float = 1.0, kind: str = "sc",
            n_neighbours: float = 58.0, velocity=(0.0, 0.0, 0.0), perturb: float = 0.0, seed: int = 0) -> Particles:
    """A lattice of ``shape`` = (nx, ny, nz) cells filling the box [0, shape * spacing).

    Give ``spacing`` or ``box`` (then the spacing is box[0] / nx, and the box
    must be a whole number of cells on every axis). ``perturb`` displaces
    every particle by a uniform random fraction of the spacing (fixed seed).
    """
    shape = tuple(int(v) for v in shape)
    if spacing is None:
        if box is None:
            raise ParameterError("lattice: give spacing or box")
        spacing = float(box[0]) / shape[0]
        if not np.allclose(np.asarray(box, dtype=float) / spacing, shape, rtol=1e-12):
            raise ParameterError(f"lattice: box {box} is not a whole number of cubic cells {shape}")
    if not (np.isfinite(rho) and rho > 0 and np.isfinite(u) and u >= 0 and spacing > 0):
        raise ParameterError("lattice: need rho > 0, u >= 0 and spacing > 0")
    pts = _cells(shape, spacing, kind)
    L = np.asarray(shape, dtype=float) * spacing
    if perturb:
        rng = np.random.default_rng(seed)
        pts = np.mod(pts + perturb * spacing * rng.uniform(-0.5, 0.5, pts.shape), L)
    n = len(pts)
    m = rho * np.prod(L) / n
    return Particles(n, fields=("u", "h", "rho"), mass=np.full(n, m), position=pts,
                     velocity=np.broadcast_to(np.asarray(velocity, dtype=float), (n, 3)), u=np.full(n, u),
                     h=np.full(n, smoothing_guess(m, rho, n_neighbours)), rho=np.full(n, rho))


def shock_tube(n_left: int, cross: int, *, left=(1.0, 1.0, 0.0), right=(0.125, 0.1, 0.0), gamma: float = 1.4,
               half_length: float = 1.0, n_neighbours: float = 58.0, kind: str = "bcc"):
    """3D periodic Riemann problem; returns (particles, box, x_interface).

    ``left``/``right`` are (rho, P, v_x). The left state has ``n_left``
    particles along [0, half_length) and ``cross`` x ``cross`` across; the
    right state has the spacing that gives its density with the same particle
    mass (``kind``: "sc" or "bcc" cells), so rho_left / rho_right must be a cube of a rational p/q with
    ``cross`` divisible by the denominator (e.g. 8 = 2^3 with even ``cross``).
    """
    rl, pl, vl = (float(v) for v in left)
    rr, pr, vr = (float(v) for v in right)
    if min(rl, rr, pl, pr) <= 0 or gamma <= 1:
        raise ParameterError("shock_tube: densities and pressures must be > 0 and gamma > 1")
    dl = half_length / n_left
    ratio = np.cbrt(rl / rr)  # spacing ratio right / left
    n_right = n_left / ratio
    cross_r = cross / ratio
    if abs(n_right - round(n_right)) > 1e-9 or abs(cross_r - round(cross_r)) > 1e-9:
        raise ParameterError(f"shock_tube: density ratio {rl / rr} needs n_left and cross divisible by "
                             f"{ratio} (the spacing ratio)")
    n_right, cross_r = int(round(n_right)), int(round(cross_r))
    dr = half_length / n_right
    width = cross * dl
    pl_pts = _cells((n_left, cross, cross), dl, kind)
    pr_pts = _cells((n_right, cross_r, cross_r), dr, kind, offset=(half_length, 0.0, 0.0))
    pos = np.concatenate([pl_pts, pr_pts])
    n_l, n = len(pl_pts), len(pl_pts) + len(pr_pts)
    m = rl * half_length * width**2 / n_l
    rho = np.where(np.arange(n) < n_l, rl, rr)
    P = np.where(np.arange(n) < n_l, pl, pr)
    vel = np.zeros((n, 3))
    vel[:, 0] = np.where(np.arange(n) < n_l, vl, vr)
    u = P / ((gamma - 1.0) * rho)
    p = Particles(n, fields=("u", "h", "rho"), mass=np.full(n, m), position=pos, velocity=vel, u=u,
                  h=smoothing_guess(m, rho, n_neighbours), rho=rho)
    return p, np.array([2.0 * half_length, width, width]), half_length
