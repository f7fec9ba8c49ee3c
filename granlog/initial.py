"""Initial states of a scene.

``initial = "uniform"``: for seed ``s`` the profile is
``numpy.random.default_rng(s).uniform(low, high, L)``, so anyone can regenerate a
run's start without granlog. An explicit array of shape (L,) is used for every seed,
one of shape (n_seeds, L) seed by seed.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

__all__ = ["initial_profiles", "uniform_profile"]


class SceneLike(Protocol):
    """What :func:`initial_profiles` reads of a :class:`~granlog.Scene` (a higher layer)."""

    @property
    def seed_list(self) -> list[int]: ...

    @property
    def initial(self) -> Any: ...

    @property
    def L(self) -> int: ...

    @property
    def low(self) -> float: ...

    @property
    def high(self) -> float: ...


def uniform_profile(seed: int, L: int, low: float, high: float) -> npt.NDArray[np.float64]:
    """The uniform random start of one seed: ``default_rng(seed).uniform(low, high, L)``."""
    return np.random.default_rng(seed).uniform(low, high, L)


def initial_profiles(scene: SceneLike) -> npt.NDArray[np.float64]:

    """Initial profiles, shape (n_seeds, L), float64, C-contiguous."""
    seeds = scene.seed_list
    if isinstance(scene.initial, str):  # "uniform" (validated by Scene)
        rho = np.stack([uniform_profile(s, scene.L, scene.low, scene.high) for s in seeds])
    else:
        arr = np.asarray(scene.initial, dtype=np.float64)
        rho = np.broadcast_to(arr, (len(seeds), scene.L)) if arr.ndim == 1 else arr
    return np.ascontiguousarray(rho, dtype=np.float64).copy()
