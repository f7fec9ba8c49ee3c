"""What every benchmark writes, written once: the machine, the results, a ratio plot.

The machine is shared, so each benchmark records the load average at its start and end
(:func:`record`) and prints it with its results (:func:`describe`); :func:`write_results`
writes its Markdown table, JSON and PNG; :func:`ratio_bars` draws wall times side by side
with the ratio that the benchmark's goal is about.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from granlog.outputs import save_figure, write_text

__all__ = ["load", "record", "describe", "write_results", "ratio_bars"]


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


def write_results(out: Path, stem: str, res: dict[str, Any], markdown: str,
                  plot: Callable[[Path], Any], *, default: Callable[[Any], Any] = float) -> None:
    """Write ``stem.md`` (``markdown``), ``stem.json`` (``res``) and ``stem.png`` (``plot``)."""
    write_text(out / f"{stem}.md", markdown)
    write_text(out / f"{stem}.json", json.dumps(res, indent=2, default=default))
    plot(out / f"{stem}.png")


def ratio_bars(path: Path, labels: Sequence[str], values: Sequence[float], title: str, *,
               width: float = 5.0) -> None:
    """A bar per wall time (seconds), titled with the ratio, saved as a PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(width, 3.4))
    ax.bar(list(labels), list(values),
           color=["tab:blue", "tab:orange", "tab:gray"][:len(values)])
    ax.set_ylabel("wall time (s)")
    ax.set_title(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
