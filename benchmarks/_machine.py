"""The machine a benchmark ran on: cores and load average, recorded and described once.

The machine is shared, so each benchmark records the load average at its start and end
(:func:`record`) and prints it with its results (:func:`describe`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

__all__ = ["load", "record", "describe"]


def load() -> tuple[float, float, float]:
    """The load average (1, 5, 15 min), or NaNs where the system does not tell."""
    try:
        return os.getloadavg()
    except (AttributeError, OSError):  # not on every platform
        nan = float("nan")
        return (nan, nan, nan)


def record(load_start: Sequence[float]) -> dict[str, Any]:
    """``{"cores", "load_start", "load_end"}``: call at the end with the start's :func:`load`."""
    return {"cores": os.cpu_count(), "load_start": list(load_start), "load_end": list(load())}


def describe(m: dict[str, Any], note: str = "shared: wall times are noisy") -> str:
    """The Markdown line ``Machine: N cores; load average ... at start ..., at end ...``."""
    def fmt(values: Sequence[float]) -> str:
        return ", ".join(f"{v:.2f}" for v in values)

    return (f"Machine: {m['cores']} cores; load average (1, 5, 15 min) at start "
            f"{fmt(m['load_start'])}, at end {fmt(m['load_end'])} ({note}).")
