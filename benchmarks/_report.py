"""What every benchmark writes, written once: the machine, the results, a ratio plot.

The machine is shared, so each benchmark records the load average at its start and end,
and on Linux the CPU time stolen by the hypervisor in between (:func:`record`), and
prints them with its results (:func:`describe`); :func:`write_results` writes its
Markdown table, JSON and PNG; :func:`ratio_bars` draws wall times side by side with the
ratio that the benchmark's goal is about.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from granlog.outputs import save_figure, write_text

__all__ = ["Load", "load", "record", "conditions", "describe", "write_results",
           "ratio_bars"]


class Load(tuple):  # type: ignore[type-arg]
    """The load average (1, 5, 15 min), with the machine's CPU counters of the moment.

    ``cpu``: the first line of ``/proc/stat`` (user, nice, system, idle, iowait, irq,
    softirq, steal, ...; clock ticks), None where the system does not tell.
    """

    cpu: list[int] | None = None


def _cpu_counters() -> list[int] | None:
    try:
        with open("/proc/stat") as f:
            head = f.readline().split()
        return [int(v) for v in head[1:]] if head and head[0] == "cpu" else None
    except (OSError, ValueError):
        return None


def load() -> Load:
    """The load average (1, 5, 15 min), or NaNs where the system does not tell."""
    try:
        out = Load(os.getloadavg())
    except (AttributeError, OSError):  # not on every platform
        nan = float("nan")
        out = Load((nan, nan, nan))
    out.cpu = _cpu_counters()
    return out


def record(load_start: Sequence[float]) -> dict[str, Any]:
    """``{"cores", "load_start", "load_end"}``: call at the end with the start's :func:`load`.

    On Linux also ``steal``: the fraction of the machine's CPU time that the hypervisor
    gave to other virtual machines between the two calls (a shared host's noise that
    the load average does not show), and ``idle``, the fraction no process used.
    """
    end = load()
    m: dict[str, Any] = {"cores": os.cpu_count(), "load_start": list(load_start),
                         "load_end": list(end)}
    start = getattr(load_start, "cpu", None)
    if start and end.cpu and len(start) >= 8 and len(end.cpu) >= 8:
        d = [b - a for a, b in zip(start[:8], end.cpu[:8], strict=True)]
        total = sum(d)
        if total > 0:
            m["steal"] = d[7] / total
            m["idle"] = (d[3] + d[4]) / total
    return m


def conditions(m: dict[str, Any]) -> str:
    """``"load A -> B"`` (1-minute averages), with ``", steal C %"`` when recorded: the
    machine's conditions for a benchmark's one-line summary."""
    text = f"load {m['load_start'][0]:.1f} -> {m['load_end'][0]:.1f}"
    return text + (f", steal {100 * m['steal']:.0f} %" if "steal" in m else "")


def describe(m: dict[str, Any], note: str = "shared: wall times are noisy") -> str:
    """The Markdown line ``Machine: N cores; load average ... at start ..., at end ...``."""
    def fmt(values: Sequence[float]) -> str:
        return ", ".join(f"{v:.2f}" for v in values)

    steal = (f"; CPU time taken by the hypervisor for other machines during the run "
             f"(steal): {100 * m['steal']:.0f} %" if "steal" in m else "")
    return (f"Machine: {m['cores']} cores; load average (1, 5, 15 min) at start "
            f"{fmt(m['load_start'])}, at end {fmt(m['load_end'])}{steal} ({note}).")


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
