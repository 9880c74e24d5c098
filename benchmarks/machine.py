"""The header every benchmark prints first: when and on what it ran, so that its output can
be pasted into docs/performance.md as it is."""

from __future__ import annotations

import datetime
import os
import platform


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe() -> str:
    """One line: the date (UTC), the CPU, the cores this process may use, the OS and the
    versions of Python and the numerical libraries."""
    from importlib.metadata import PackageNotFoundError, version

    def v(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "-"

    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    libs = ", ".join(f"{n} {v(n)}" for n in ("numpy", "scipy", "numba", "hmmlearn", "pybullet"))
    return (f"{now}; {_cpu_model()}, {usable} of {os.cpu_count()} cores; {platform.platform()}; "
            f"Python {platform.python_version()}, {libs}")
