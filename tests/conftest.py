"""Fixtures shared by the test suite: seeded RNG and Plummer spheres.

Floating-point errors raise in tests (np.errstate(all="raise")), as SWIFT's
feenableexcept does, so a silent NaN in a tested path fails the test.
"""

from __future__ import annotations

import numpy as np
import pytest

# the ``measured`` fixture and ``--measured FILE`` (tests/measured_values.py, docs/validation.md)
from measured_values import measured, pytest_addoption, pytest_configure, pytest_sessionfinish  # noqa: F401


@pytest.fixture(autouse=True)
def _fp_errors_raise():
    with np.errstate(all="raise"):
        yield


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


@pytest.fixture(scope="session")
def plummer2000():
    from codes.ic import plummer

    return plummer(2000, seed=1)

