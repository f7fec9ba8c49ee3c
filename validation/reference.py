"""A tight, independent solve of Eq. (9) (and of the semi-discrete Eq. (6) for dz < 1).

``scipy.integrate.solve_ivp`` with an implicit method (Radau by default, BDF as the
second opinion) and the exact tridiagonal Jacobian of :func:`granlog_validation.model.jacobian`
as a sparse matrix, at rtol = 1e-10. It shares no code with granlog's solvers and is
the yardstick that FiPy and granlog are compared against.
"""

from __future__ import annotations

import time as _time

import numpy as np
from scipy.integrate import solve_ivp

from .curves import Curves
from .model import jacobian, rhs

__all__ = ["solve_reference", "solve_map_twin", "ReferenceFailure"]


class ReferenceFailure(RuntimeError):
    """The reference integrator did not reach the last requested time."""


def solve_reference(rho0, times, *, gamma=1.0, D=1.0, law="exponential", dz=1.0,
                    rtol=1e-10, atol=1e-14, method="Radau", name="reference",
                    convention="lattice", keep_profiles=True):
    """Integrate d rho_i/dt = (D/dz)(F_{i+1} - F_i) (Eq. (9) for dz = 1) from ``rho0``.

    Parameters
    ----------
    rho0 : array_like, shape (N,)
        Initial cell densities in [0, 1].
    times : array_like
        Increasing output times, the first >= 0 (0 returns ``rho0``).
    gamma, D : float
        Model parameters.
    law : {"exponential", "fermi"}
        Mobility law.
    dz : float
        Cell size (1 = the lattice).
    rtol, atol : float
        Tolerances handed to ``solve_ivp``.
    method : {"Radau", "BDF"}
        Implicit integrator.
    name, convention, keep_profiles
        Passed on to :class:`~granlog_validation.curves.Curves`.

    Returns
    -------
    Curves
        With ``info`` holding the number of rhs/Jacobian evaluations and the run time.

    Raises
    ------
    ReferenceFailure
        When the integrator stops early, with its message and the time reached.
    """
    rho0 = np.asarray(rho0, dtype=np.float64)
    times = np.asarray(times, dtype=np.float64)
    if np.any(np.diff(times) <= 0) or times[0] < 0:
        raise ValueError("times must be non-negative and strictly increasing")
    kw = {"gamma": gamma, "D": D, "law": law, "dz": dz}
    t0 = _time.perf_counter()
    out = np.empty((times.size, rho0.size))
    start = 0
    if times[0] == 0.0:
        out[0] = rho0
        start = 1
    nfev = njev = 0
    if start < times.size:
        sol = solve_ivp(
            lambda t, y: rhs(y, **kw),
            (0.0, float(times[-1])),
            rho0,
            method=method,
            t_eval=times[start:],
            jac=lambda t, y: jacobian(y, **kw),
            rtol=rtol,
            atol=atol,
        )
        if sol.status != 0 or sol.y.shape[1] != times.size - start:
            reached = sol.t[-1] if sol.t.size else 0.0
            raise ReferenceFailure(
                f"{method} stopped at t = {reached:.6g} of {times[-1]:.6g}: {sol.message}"
            )
        out[start:] = sol.y.T
        nfev, njev = int(sol.nfev), int(sol.njev)
    info = {"method": method, "rtol": rtol, "atol": atol, "nfev": nfev, "njev": njev,
            "seconds": _time.perf_counter() - t0,
            "min_rho": float(out.min()), "max_rho": float(out.max())}
    return Curves.from_profiles(name, times, out, dz=dz, convention=convention,
                                keep=keep_profiles, info=info)


def solve_map_twin(rho0, times, *, gamma=1.0, D=1.0, law="exponential", name="map twin"):
    """The map Eq. (10), rho(t+1) = rho(t) + D (F(z+1, t) - F(z, t)), in plain numpy.

    The suite's own twin of granlog's compiled map (forward Euler of Eq. (9) with
    dt = 1), for integer ``times``; it costs about 10 microseconds per step.

    Returns
    -------
    Curves
        Lattice convention, with profiles.
    """
    rho = np.array(rho0, dtype=np.float64)
    times = np.asarray(times, dtype=np.float64)
    if np.any(times != np.round(times)):
        raise ValueError("the map counts whole steps: times must be integers")
    out = np.empty((times.size, rho.size))
    step = 0
    t0 = _time.perf_counter()
    for k, t in enumerate(times.astype(np.int64)):
        while step < t:
            rho += rhs(rho, gamma=gamma, D=D, law=law)
            step += 1
        out[k] = rho
    info = {"seconds": _time.perf_counter() - t0, "steps": step}
    return Curves.from_profiles(name, times, out, info=info)
