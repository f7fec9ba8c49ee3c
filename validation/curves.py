"""The common currency of the suite: one solution's observables at the compared times."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .model import observables

__all__ = ["Curves"]


@dataclass
class Curves:
    """Observables of one solution at a set of times.

    Attributes
    ----------
    name : str
        Label used in tables and plots (e.g. ``"reference"``, ``"fipy dz=1"``).
    time : ndarray, shape (T,)
        Model times.
    density : ndarray, shape (T,)
        Average density B^2 / (2 H), in the lattice height convention unless
        ``convention`` says otherwise.
    H, mass, interface, gap : ndarray, shape (T,) or None
        As in :func:`granlog_validation.model.observables` (``mass`` as a function of time,
        so that its conservation can be checked).
    rho : ndarray, shape (T, N) or None
        Profiles, when kept.
    dz : float
        Cell size of the solution (1 for the lattice).
    convention : str
        Height convention of ``H`` and ``density``.
    info : dict
        Diagnostics (work counters, run time, solver messages).
    """

    name: str
    time: np.ndarray
    density: np.ndarray
    H: np.ndarray | None = None
    mass: np.ndarray | None = None
    interface: np.ndarray | None = None
    gap: np.ndarray | None = None
    rho: np.ndarray | None = None
    dz: float = 1.0
    convention: str = "lattice"
    info: dict = field(default_factory=dict)

    @classmethod
    def from_profiles(cls, name, time, rho, *, dz=1.0, convention="lattice", keep=True,
                      threshold=1e-6, info=None):
        """Compute the observables of profiles ``rho`` (T, N) at ``time`` (T,)."""
        rho = np.asarray(rho, dtype=np.float64)
        obs = observables(rho, dz, convention=convention, threshold=threshold)
        return cls(name=name, time=np.asarray(time, dtype=np.float64),
                   density=obs["density"], H=obs["H"], mass=obs["mass"],
                   interface=obs["interface"], gap=obs["gap"], rho=rho if keep else None,
                   dz=dz, convention=convention, info=dict(info or {}))

    def mass_drift(self):
        """max_t |B(t) - B(0)| / B(0), the relative mass error of the solve."""
        if self.mass is None:
            return float("nan")
        return float(np.max(np.abs(self.mass - self.mass[0])) / abs(self.mass[0]))
