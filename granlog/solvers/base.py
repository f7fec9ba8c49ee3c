"""What every solver returns: plain arrays that :mod:`granlog.dataset` labels."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SolverResult", "UnstableRunError", "SolverFailure"]


class UnstableRunError(RuntimeError):
    """A run left 0 <= rho <= 1 or turned non-finite; says seed, step and site."""

    def __init__(self, message, *, seed=None, step=None, site=None, time=None):
        super().__init__(message)
        self.seed, self.step, self.site, self.time = seed, step, site, time


class SolverFailure(RuntimeError):
    """An adaptive solver could not go on; says the time reached and the diagnosis."""

    def __init__(self, message, *, seed=None, time=None):
        super().__init__(message)
        self.seed, self.time = seed, time


@dataclass
class SolverResult:
    """Arrays produced by a solver for a batch of seeds.

    Shapes: ``n`` seeds, ``T`` output times, ``L`` sites.

    Attributes
    ----------
    time : (T,) output times relative to the origin
    density, H, gap : (n, T) float64
    interface : (n, T) int64
    mass : (n,) the conserved mass B
    rho_last : (n, L) the state at the last output time (for resuming)
    t_last : (n,) absolute model time of ``rho_last``
    rho : (n, T, L) or None, only when profiles were asked for
    t_origin : (n,) or None, absolute time of the origin when origin = "gap"
    attrs : dict of solver diagnostics (added to the dataset attrs)
    """

    time: np.ndarray
    density: np.ndarray
    H: np.ndarray
    interface: np.ndarray
    gap: np.ndarray
    mass: np.ndarray
    rho_last: np.ndarray | None
    t_last: np.ndarray
    rho: np.ndarray | None = None
    t_origin: np.ndarray | None = None
    attrs: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
