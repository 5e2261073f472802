"""The machine a benchmark runs on, named in the first line of every table."""

from __future__ import annotations

import platform

__all__ = ["cpu_name", "kernels_line"]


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


def kernels_line() -> str:
    """Which instruction set the compiled kernels run and why (codes._native.info())."""
    from codes._native import info

    i = info()
    return f"kernels: {i['isa']} ({i['reason']}; CODES_SIMD forces one of {', '.join(i['usable'])})"
