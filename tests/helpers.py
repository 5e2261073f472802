"""Shared helpers for the tests: tolerances from tolerances.toml and error measures."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

_TOL = tomllib.loads((Path(__file__).parent / "tolerances.toml").read_text())


def tol(key: str) -> float:
    """A tolerance from tests/tolerances.toml, e.g. tol("direct.twin_rel")."""
    section, name = key.split(".")
    return float(_TOL[section][name])


def rel_err(a, b) -> float:
    """max over rows of |a - b| / |b| (vectors) or over elements (scalars)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.ndim == 2:
        return float(np.max(np.linalg.norm(a - b, axis=1) / np.linalg.norm(b, axis=1)))
    return float(np.max(np.abs(a - b) / np.abs(b)))


def measured_order(dts, errs) -> float:
    """Least-squares slope of log(err) against log(dt)."""
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


def mpiexec():
    """The venv's mpiexec (the mpich wheel's) or one on PATH, or None; and whether mpi4py imports."""
    import importlib.util
    import shutil
    import sys

    exe = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")
    return exe if exe and importlib.util.find_spec("mpi4py") else None


def mpirun(ranks: int, script, *args, timeout: float = 300):
    """``mpiexec -n ranks python -m mpi4py script args`` with one OpenMP thread per rank (ranks=None: plain
    python, the serial path); the CompletedProcess, output captured."""
    import os
    import subprocess
    import sys

    cmd = [sys.executable, str(script), *map(str, args)]
    if ranks is not None:
        cmd = [mpiexec(), "-n", str(ranks), sys.executable, "-m", "mpi4py", str(script), *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, OMP_NUM_THREADS="1"))
