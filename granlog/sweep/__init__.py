"""Sweeps: a scene with lists of values for some fields, run as one labelled Dataset.

A scene's ``sweep`` table gives lists of values for model or initial-state fields::

    [sweep]
    gamma = [0.8, 1.0, 1.5]
    D = [0.5, 1.0]

The grid is the outer product, in the order of the table; member (gamma, D) is the
base scene with those two fields replaced (built and validated once, when the scene is
made: :attr:`granlog.Scene.members`). The result has the swept fields as plain leading
dimensions (gamma, D, seed, time[, z]) and ``status`` / ``reason`` over (gamma, D).

The package, one module per step:

- :mod:`~granlog.sweep.plan`: members x chunks of seeds -> tasks;
- :mod:`~granlog.sweep.execute`: run the tasks on Dask (in-process threads, a
  LocalCluster, or an existing scheduler) and report each as it finishes;
- :mod:`~granlog.sweep.store`: the task store next to an archive (resume);
- :mod:`~granlog.sweep.combine`: the Dataset from the per-task results;
- :mod:`~granlog.sweep.api`: :func:`run_sweep` and :func:`sweep_to_archive`.

A member above the stability bound of the map (``check = true``) is recorded failed
without running; with ``check = false`` a member that blows up is recorded failed with
the step and site. See ``docs/sweeps.md``.
"""

from __future__ import annotations

from ..fields import SWEEPABLE
from .api import SweepReport, run_sweep, sweep_to_archive
from .plan import SweepPlan, Task, plan_sweep

__all__ = ["SWEEPABLE", "plan_sweep", "SweepPlan", "Task", "run_sweep", "sweep_to_archive",
           "SweepReport"]
