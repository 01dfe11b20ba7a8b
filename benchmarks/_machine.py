"""The machine a benchmark ran on, and a median timer."""

from __future__ import annotations

import os
import platform
import timeit

import numpy as np


def machine() -> str:
    """CPU model, core count and the numeric stack's versions."""
    import pinocchio as pin

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, pin {pin.__version__}"


def median_s(fn, number=1, repeat=5) -> float:
    """Median wall time [s] of ``fn`` over ``repeat`` runs of ``number`` calls, per call."""
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeat)) / number)
