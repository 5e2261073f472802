"""SPH kernels: normalisation, compact support, monotonic, C++ == NumPy, dW/dH."""

import numpy as np
import pytest
from helpers import tol

from codes.errors import ParameterError
from codes.hydro import KERNELS, kernel, kernel_native


@pytest.mark.parametrize("name", KERNELS)
def test_kernel_is_normalised_compact_and_decreasing(name):
    H = 0.7
    r = np.linspace(0.0, H, 20001)
    W, dWdr, _ = kernel(name, r, H)
    f = 4 * np.pi * r**2 * W
    simpson = (r[1] - r[0]) / 3 * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum())
    assert abs(simpson - 1.0) < tol("sph.kernel_norm")
    out = kernel(name, np.array([H, 1.5 * H]), H)
    assert all(np.all(v == 0.0) for v in out)
    assert np.all(dWdr <= 0.0) and np.all(np.diff(W) <= 1e-15)


@pytest.mark.parametrize("name", KERNELS)
def test_native_kernel_matches_numpy_twin(name):
    r = np.linspace(0.0, 1.3, 1001)
    for a, b in zip(kernel_native(name, r, 1.1), kernel(name, r, 1.1)):
        assert np.allclose(a, b, rtol=tol("sph.kernel_twin_rel"), atol=tol("sph.kernel_twin_rel") * np.abs(b).max())


@pytest.mark.parametrize("name", KERNELS)
def test_dW_dH_matches_central_difference(name):
    r = np.linspace(0.01, 0.95, 200)
    H, e = 1.0, 1e-6
    _, _, dWdH = kernel(name, r, H)
    num = (kernel(name, r, H + e)[0] - kernel(name, r, H - e)[0]) / (2 * e)
    assert np.max(np.abs(dWdH - num)) < tol("sph.kernel_dH_rel") * np.abs(dWdH).max()


def test_unknown_kernel_is_refused():
    with pytest.raises(ParameterError, match="kernel must be one of"):
        kernel("gaussian", [0.1], 1.0)
