"""One progress line for a scene run on a terminal: model time, steps, wall time and ETA, rewritten in place."""

from __future__ import annotations

import sys

__all__ = ["ProgressLine", "fast_progress"]


class ProgressLine:
    """A scene's ``progress(scene, label, row)``: rewrites one line on ``stream`` if it is a terminal.

    ``row`` holds the model time ``t``, the run's last output time ``t_end``,
    the wall time ``wall`` [s] since the run's start and, where the scene
    counts them, ``steps``. The ETA assumes
    the rest of the run goes at the mean model-time rate so far, t / wall.
    Off a terminal nothing is written. :meth:`close` ends the line.
    """

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.shown = False

    def __call__(self, scene: str, label: str, row: dict) -> None:
        if not self.stream.isatty():
            return
        t, t_end, wall = row["t"], row["t_end"], row["wall"]
        eta = f"{wall * (t_end - t) / t:.1f} s" if t > 0 else "-"
        steps = f"  steps {row['steps']}" if "steps" in row else ""
        name = f"{scene} {label}" if label else scene
        text = f"{name}: t = {t:.4g} / {t_end:.4g}{steps}  wall {wall:.1f} s  ETA {eta}"
        self.stream.write(f"\r{text:<79}")  # padded: a shorter line leaves nothing of the last one
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


def fast_progress(progress, system, t_end: float):
    """runner.drive's ``progress`` for a FAST scene: ``progress`` with t_end and the gravity steps in the row."""
    return lambda scene, integrator, row: progress(scene, integrator, {**row, "t_end": t_end,
                                                                       "steps": system.counters.gravity_steps})
