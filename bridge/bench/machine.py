"""The machine a benchmark runs on, named in the first line of every table."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
from pathlib import Path

__all__ = ["cpu_name", "kernels_line", "machine_line", "provenance", "pyplot"]


def cpu_name() -> str:
    """The CPU's model name (/proc/cpuinfo), else what the platform module reports."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_line() -> str:
    """The machine as stored with a result: CPU model, logical CPUs, architecture."""
    return f"{cpu_name()}, {os.cpu_count()} CPUs, {platform.machine()}"


def pyplot():
    """matplotlib.pyplot on the file-only Agg backend, or None without the ``plot`` extra (plots are skipped)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def kernels_line() -> str:
    """Which instruction set the compiled kernels run and why (codes._native.info())."""
    from codes._native import info

    i = info()
    return f"kernels: {i['isa']} ({i['reason']}; CODES_SIMD forces one of {', '.join(i['usable'])})"


def _commit() -> str | None:
    """The git commit the package runs from, with "+dirty" if its code has uncommitted changes; None outside git."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--",
                                ".", ":!docs/results"],  # stored results being rewritten are not code changes
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty else "")


def provenance(argv: list[str] | None = None) -> dict:
    """Where a stored result came from: the command, machine, kernels, threads, commit, load average and date.

    Written into every ``--json`` result so that a number in docs/ names its command and machine.
    """
    from codes._native import info

    i = info()
    args = sys.argv[1:] if argv is None else list(argv)
    return {"command": " ".join(["python -m bridge", *args]),
            "machine": machine_line(),
            "kernels": i["isa"], "threads": int(os.environ.get("OMP_NUM_THREADS") or i["max_threads"]),
            "commit": _commit(), "load_average": _load(),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}


def _load() -> float | None:
    """The 1-minute load average when the result is written (above the core count: wall times are loaded)."""
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None
