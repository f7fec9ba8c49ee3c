"""Progress output: the one place that decides whether and how progress is shown.

Long work shows a tqdm bar (model time for a run, tasks for a sweep) and short status
lines, on standard error, when progress is *enabled*:

- ``True`` or ``False``: as asked;
- ``None`` (the default everywhere): when standard error is a terminal, or inside a
  Jupyter kernel (where standard error is not a terminal, and ``tqdm.auto`` draws a
  notebook widget). Redirected output (``2> log.txt``, CI logs) gets no bars.

Nothing else in granlog creates a bar or prints progress.
"""

from __future__ import annotations

import sys
from typing import Any, Protocol

__all__ = ["enabled", "time_bar", "task_bar", "status", "in_notebook", "Bar"]


class Bar(Protocol):
    """What granlog uses of a tqdm bar."""

    def update(self, n: float = 1) -> Any: ...

    def close(self) -> None: ...

    def set_postfix(self, *args: Any, **kwargs: Any) -> None: ...


def in_notebook() -> bool:
    """True inside a Jupyter (IPython kernel) session."""
    ipython = sys.modules.get("IPython")
    if ipython is None or "ipykernel" not in sys.modules:
        return False
    try:
        shell = ipython.get_ipython()
    except Exception:  # noqa: BLE001 (any failure means: not a notebook)
        return False
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def enabled(flag: bool | None) -> bool:
    """Whether to show progress for ``flag`` (see the module notes for ``None``)."""
    if flag is not None:
        return bool(flag)
    try:
        tty = sys.stderr.isatty()
    except (AttributeError, ValueError):  # closed or replaced stderr
        tty = False
    return tty or in_notebook()


def _tqdm() -> Any:
    from tqdm.auto import tqdm  # tqdm loads only when a bar is drawn

    return tqdm


def time_bar(total: float, flag: bool | None, desc: str) -> Bar | None:
    """A bar over model time (solvers call ``bar.update(dt)``), or None when disabled."""
    if not enabled(flag):
        return None
    return _tqdm()(
        total=float(total), desc=desc, unit="t", unit_scale=True, leave=False,
        bar_format="{l_bar}{bar}| t = {n:.3g} of {total:.3g} [{elapsed}<{remaining}]",
    )


def task_bar(total: int, flag: bool | None, desc: str, *, initial: int = 0,
             unit: str = "task") -> Bar | None:
    """A bar over a count of tasks (sweep tasks, fits, evaluations), or None."""
    if not enabled(flag):
        return None
    return _tqdm()(total=total, initial=initial, desc=desc, unit=unit, dynamic_ncols=True)


def status(message: str, flag: bool | None) -> None:
    """Print a one-line status message on standard error when progress is enabled."""
    if enabled(flag):
        print(message, file=sys.stderr, flush=True)
