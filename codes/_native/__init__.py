"""Compiled kernels (``codes._native._core``) and the check that they match this package.

Kernels are pure functions over flat float64 arrays; validation happens in the
Python layer that calls them (``codes.gravity.direct`` and friends).
"""

from importlib import metadata as _metadata

try:
    from . import _core
except ImportError as exc:  # pragma: no cover - exercised only on a broken install
    raise ImportError(
        "the compiled core codes._native._core is missing: this 'codes' package was imported "
        f"from {__path__[0]!r}, which has no built extension. Install the project with "
        "`pip install .` (or `pip install -e .` for development) and import it from there."
    ) from exc

try:
    _dist_version = _metadata.version("fastbridge")
except _metadata.PackageNotFoundError:  # pragma: no cover
    _dist_version = None
if _dist_version is not None and _dist_version != _core.__version__:  # pragma: no cover
    raise ImportError(
        f"codes._native._core was built for version {_core.__version__} but the installed "
        f"package is {_dist_version}: rebuild with `pip install .`"
    )



def info() -> dict:
    """Which instruction set the kernels run and why (``isa``, ``reason``), the sets this CPU can run
    (``usable``), vector lanes and OpenMP. ``CODES_SIMD=scalar|avx2|avx512|neon`` in the environment
    forces a set; one the CPU lacks is refused (RuntimeError) at import."""
    return _core.info()


info()  # an unusable CODES_SIMD fails here, at import, with the reason

__all__ = ["_core", "info"]
