"""Plan a run as tasks: members of the sweep grid x chunks of seeds.

Each (member, chunk of seeds) is one :class:`Task`, run by :mod:`granlog.sweep.execute`.
The members come from the scene itself (:attr:`granlog.Scene.members`, built and
validated once when the scene was made); a member above the stability bound of the map
has no tasks and is recorded failed. Results do not depend on the chunking: each seed
is independent and starts from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import SceneError
from ..scene import Member, Scene

__all__ = ["Task", "SweepPlan", "plan_sweep", "default_seeds_per_task", "TARGET_TASKS",
           "MAX_SEEDS_PER_TASK"]

#: Default target number of tasks when choosing the seed chunks (machine-independent,
#: so that a resumed sweep chunks like the first run).
TARGET_TASKS = 32
#: Largest default number of seeds per task.
MAX_SEEDS_PER_TASK = 256


@dataclass(frozen=True)
class Task:
    """One unit of work: member ``member`` (flat index) and seed chunk ``chunk``."""

    name: str
    member: int
    chunk: int
    scene: Scene  # a plain Scene (no sweep) holding this chunk's seeds


@dataclass
class SweepPlan:
    """The expanded grid: members, seed chunks and tasks."""

    scene: Scene
    dims: tuple[str, ...]
    coords: dict[str, list[Any]]
    members: list[Member]
    seed_chunks: list[list[int]]
    tasks: list[Task] = field(default_factory=list)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(self.coords[d]) for d in self.dims)

    @property
    def seeds_per_task(self) -> int:
        return len(self.seed_chunks[0])

    @property
    def L_max(self) -> int:
        return max(self.coords["L"]) if "L" in self.coords else self.scene.L


def default_seeds_per_task(n_seeds: int, n_members: int) -> int:
    """Seeds per task: enough tasks (about :data:`TARGET_TASKS`) to keep workers busy."""
    chunks_per_member = max(1, math.ceil(TARGET_TASKS / max(1, n_members)))
    return max(1, min(MAX_SEEDS_PER_TASK, math.ceil(n_seeds / chunks_per_member)))


def plan_sweep(scene: Scene, *, seeds_per_task: int | None = None) -> SweepPlan:
    """Expand a scene (with or without a sweep) into members and tasks.

    Parameters
    ----------
    scene : Scene
    seeds_per_task : int, optional
        Seeds per task (default :func:`default_seeds_per_task`). Results do not depend
        on it.

    Returns
    -------
    SweepPlan
    """
    members = list(scene.members)
    dims = scene.sweep_dims
    coords = {d: list(scene.sweep[d]) for d in dims}
    seeds = scene.seed_list
    k = seeds_per_task or default_seeds_per_task(len(seeds), len(members))
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise SceneError(f"seeds_per_task = {seeds_per_task!r} is not an integer >= 1")
    k = int(k)
    rows = [list(range(i, min(i + k, len(seeds)))) for i in range(0, len(seeds), k)]
    plan = SweepPlan(scene, dims, coords, members, [[seeds[r] for r in c] for c in rows])
    for m in members:
        if m.scene is None:
            continue
        for c, chunk_rows in enumerate(rows):
            change: dict[str, Any] = {"seeds": [seeds[r] for r in chunk_rows]}
            init = m.scene.initial
            if not isinstance(init, str) and np.ndim(init) == 2:
                change["initial"] = np.asarray(init)[chunk_rows]
            plan.tasks.append(Task(f"m{m.index:06d}-c{c:05d}", m.index, c,
                                   m.scene.replace(**change)))
    return plan
