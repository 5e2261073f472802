"""The run-time registry of codes: ``@register`` a class, look it up by name.

The contract test suite (tests/contract) and the docs generator iterate over
this list, so registering a code subjects it to the contract tests.
"""

from __future__ import annotations

__all__ = ["register", "get", "available"]

_CODES: dict[str, type] = {}


def register(cls: type) -> type:
    """Class decorator: make ``cls`` findable as ``codes.get(cls.name)``."""
    name = getattr(cls, "name", None)
    if not name or not isinstance(name, str):
        raise TypeError(f"{cls.__name__} needs a class attribute `name` to be registered")
    if name in _CODES and _CODES[name] is not cls:
        raise ValueError(f"a code named {name!r} is already registered ({_CODES[name].__name__})")
    _CODES[name] = cls
    return cls


def get(name: str) -> type:
    """The registered code class called ``name``."""
    try:
        return _CODES[name]
    except KeyError:
        raise KeyError(f"no code named {name!r}; registered: {sorted(_CODES)}") from None


def available(kind: type | None = None) -> dict[str, type]:
    """Registered codes, optionally only subclasses of ``kind`` (e.g. GravityCode)."""
    return {n: c for n, c in _CODES.items() if kind is None or issubclass(c, kind)}
