"""Typed exceptions: every error raised on purpose is a :class:`CodeError`.

Each is also a builtin (ValueError/RuntimeError) so generic handlers still work.
"""

__all__ = ["CodeError", "ParameterError", "ParticleError", "SnapshotError", "StateError", "TimeError", "UnitError"]


class CodeError(Exception):
    """Base class of every error this framework raises on purpose."""


class UnitError(CodeError, ValueError):
    """A quantity has the wrong dimension, or physical units meet a code without a converter."""


class ParameterError(CodeError, ValueError):
    """A code parameter is unknown or out of its allowed range."""


class ParticleError(CodeError, ValueError):
    """Particle data is malformed: shape, length, NaN/inf, non-positive mass, unknown field."""


class TimeError(CodeError, ValueError):
    """A requested time is invalid (before model_time, non-finite) or a step underflowed."""


class StateError(CodeError, RuntimeError):
    """A call is not allowed in the code's current state (stopped, unsynchronised, ...)."""


class SnapshotError(CodeError, ValueError):
    """A snapshot cannot be written or read: bad input, another layout version, a truncated or incomplete file."""
