"""The scene registry: each scene declares itself once, and the command line is made from the declarations.

A :class:`Scene` gives its name, one line on what it is, the codes it builds,
its parameters (:class:`Parameter`: default, unit, help) and one
``run(progress=..., **values)`` (``values``: declared parameters by name; the
scene's defaults stand for those left out) with one ``table(results)``. The
FAST scenes' ``run`` also takes ``integrator``, ``checkpoint`` and
``snapshots`` (bridge.runner). ``python -m bridge run`` takes its choices,
its help, its options and its ``--set`` checks from :data:`SCENES`; scene
modules call :func:`register` when imported (``bridge.scenes`` imports them
all).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Callable

import astropy.units as u
import numpy as np

__all__ = ["SCENES", "Parameter", "Scene", "declared", "output_times", "register"]


@dataclass(frozen=True)
class Parameter:
    """One parameter of a scene.

    ``unit``: "" for pure numbers and choices; a physical unit (``"Myr"``) or
    the scene's code unit in words (``"N-body time"``). ``option``: it has a
    command-line option of its own (``--n``, ``--t-end``); the others are set
    with ``--set NAME=VALUE``.
    """

    name: str
    default: Any
    unit: str
    help: str
    option: bool = False
    choices: tuple[str, ...] | None = None

    @property
    def kind(self) -> type:
        """int, float or str: the type of the command-line option's value."""
        if isinstance(self.default, str):
            return str
        return int if isinstance(self.default, (int, np.integer)) else float

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    def parse(self, text: str):
        """The value of ``--set NAME=TEXT``: a number (int where it is one), in the unit of a Quantity default.

        Raises ValueError naming the parameter and what it takes."""
        try:
            number = int(text) if text.lstrip("-").isdigit() else float(text)
        except ValueError:
            raise ValueError(f"--set {self.name}: {text!r} is not a number") from None
        if isinstance(self.default, u.Quantity):  # e.g. sn_rate=5 in 1 / Myr; the build reads the string
            return str(number * self.default.unit)
        return number


@dataclass(frozen=True)
class Scene:
    """A named scene: what it is, the codes it needs, its parameters, its run and its table.

    ``count(n)``: the particle number the scene gives for ``--n n`` where
    that can differ from n, with ``count_why`` saying why (None: it gives n).
    ``fast``: coupled by FAST (or Ind), so it takes --integrator, checkpoints
    and snapshots, and ``python -m bridge report`` sweeps it.
    """

    name: str
    what: str
    codes: tuple[str, ...]
    parameters: tuple[Parameter, ...]
    run: Callable[..., dict]
    table: Callable[[list[dict]], str]
    fast: bool = False
    count: Callable[[int], int] | None = None
    count_why: str = ""

    def parameter(self, name: str) -> Parameter | None:
        return next((p for p in self.parameters if p.name == name), None)

    @property
    def options(self) -> tuple[Parameter, ...]:
        return tuple(p for p in self.parameters if p.option)

    @property
    def settings(self) -> tuple[Parameter, ...]:
        """The parameters set with ``--set NAME=VALUE``."""
        return tuple(p for p in self.parameters if not p.option)

    def line(self) -> str:
        """One line for ``python -m bridge run --list``."""
        return f"{self.name:<18} {self.what} [codes: {', '.join(self.codes)}]"


SCENES: dict[str, Scene] = {}
"""Every registered scene by name, in the order of registration."""


def register(scene: Scene) -> Scene:
    """Add ``scene`` to :data:`SCENES`; an option must mean the same type in every scene that has it."""
    if scene.name in SCENES:
        raise ValueError(f"scene {scene.name!r} is registered twice")
    for p in scene.options:
        for other in SCENES.values():
            q = other.parameter(p.name)
            if q is not None and q.option and (q.kind, q.choices) != (p.kind, p.choices):
                raise ValueError(f"scene {scene.name}: option {p.flag} takes {_values(p)}, but {_values(q)} in "
                                 f"scene {other.name}; rename one of them")
    SCENES[scene.name] = scene
    return scene


def _values(p: Parameter) -> str:
    return p.kind.__name__ + (f" in {p.choices}" if p.choices else "")


def declared(fn: Callable, *specs: tuple[str, ...], option: bool = False) -> tuple[Parameter, ...]:
    """Parameters ``(name, unit, help, *choices)`` of ``fn`` (a scene's run or build), defaults from its signature."""
    params = inspect.signature(fn).parameters
    return tuple(Parameter(name, params[name].default, unit, help, option, tuple(choices) or None)
                 for name, unit, help, *choices in specs)


def output_times(t_end: float, outputs: int) -> np.ndarray:
    """The output times of a FAST scene: ``outputs`` even steps to exactly ``t_end``.

    FAST ends exactly at any time (an end off its dt_max ladder is made a
    sync point, codes.timeline.final_ladder), so these are the times asked
    for; the last one is ``t_end`` to the bit."""
    return np.linspace(0.0, t_end, outputs + 1)[1:]
