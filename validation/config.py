"""Settings of the two runs of the suite (``quick`` inside the tests, ``full``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Config", "QUICK", "FULL", "initial_profile", "log_times"]


@dataclass(frozen=True)
class Config:
    """What the suite runs.

    Attributes
    ----------
    name : str
        ``"quick"`` or ``"full"``.
    L, gamma, D, law, seed, low, high
        The lattice scene compared across all solvers: sites 1..L, initial densities
        ``numpy.random.default_rng(seed).uniform(low, high, L)`` (granlog's convention).
    t_max : float
        Last compared time of the lattice scene (reference, ode, mean field, Eq. (30)).
    map_t_max : float
        Last time of granlog's map (it costs L updates per unit time).
    own_map_t_max : float
        Last time of the suite's own forward-Euler twin of the map (plain numpy).
    per_decade : int
        Output times per decade (rounded to integers, as the map needs).
    fipy_scenes : tuple of (L, laws, t_max)
        FiPy (dz = 1) solves against Eq. (9): lattice size, mobility laws (columns of
        one solve) and last time. The first scene also gets the dt-convergence study;
        a scene with the lattice scene's L and law joins the comparison tables.
    fipy_order_t_max : float
        Window of the dt-convergence study (replays with 2 dt and 4 dt).
    cont_L, cont_t_max, cont_dzs
        Continuum study: column height, last time, cell sizes (coarsest first, each
        half the previous).
    cont_fipy_dzs, cont_fipy_t_max
        FiPy solves of the continuum grids (compared with the tight solve on the same
        grid).
    mf_t_max : float
        Mean field and Eq. (30) are also compared with each other up to this time.
    """

    name: str
    L: int
    t_max: float
    map_t_max: float
    own_map_t_max: float
    per_decade: int
    fipy_scenes: tuple
    fipy_order_t_max: float
    cont_L: int
    cont_t_max: float
    cont_dzs: tuple
    cont_fipy_dzs: tuple
    cont_fipy_t_max: float
    gamma: float = 1.0
    D: float = 1.0
    law: str = "exponential"
    seed: int = 0
    low: float = 0.0
    high: float = 1.0
    mf_t_max: float = 1e15

    def as_dict(self):
        return asdict(self)


QUICK = Config(name="quick", L=32, t_max=1e5, map_t_max=1e5, own_map_t_max=1e5,
               per_decade=8, fipy_scenes=((32, ("exponential",), 20.0),),
               fipy_order_t_max=10.0, cont_L=32, cont_t_max=1e4,
               cont_dzs=(1.0, 0.5, 0.25, 0.125), cont_fipy_dzs=(), cont_fipy_t_max=0.0)

FULL = Config(name="full", L=1024, t_max=1e10, map_t_max=1e7, own_map_t_max=1e5,
              per_decade=10,
              fipy_scenes=((64, ("exponential", "fermi"), 1e5), (1024, ("exponential",), 100.0)),
              fipy_order_t_max=100.0, cont_L=64, cont_t_max=1e6,
              cont_dzs=(1.0, 0.5, 0.25, 0.125, 0.0625), cont_fipy_dzs=(0.5, 0.25),
              cont_fipy_t_max=100.0)


def initial_profile(L, seed=0, low=0.0, high=1.0):
    """``numpy.random.default_rng(seed).uniform(low, high, L)``: granlog's initial state."""
    return np.random.default_rng(seed).uniform(low, high, L)


def log_times(t_max, per_decade, *, t_min=1.0, extra=()):
    """0, then integer times log-spaced from ``t_min`` to ``t_max`` (duplicates dropped)."""
    n = max(2, int(round(per_decade * np.log10(t_max / t_min))) + 1)
    t = np.unique(np.round(np.geomspace(t_min, t_max, n)))
    t = np.union1d(t, np.asarray(extra, dtype=np.float64))
    return np.concatenate([[0.0], t[t > 0]])
