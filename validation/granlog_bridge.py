"""The only place where the suite calls granlog, and only through its public API.

``granlog.run(granlog.Scene(...))`` for the solvers ``map``, ``ode``, ``meanfield``
and ``asymptotic``, and ``granlog.fit_knight`` when it is importable. A solver that
granlog does not provide yet (``NotImplementedError``, or ``run``/``Scene`` missing)
is reported as "not available"; any other exception as "failed: <message>".
"""

from __future__ import annotations

import time as _time

import numpy as np

from .curves import Curves

__all__ = ["run_granlog", "granlog_knight", "Outcome"]


class Outcome:
    """Result of asking granlog for a curve: ``curves`` (or None), ``status``, ``ds``."""

    def __init__(self, curves=None, status="ok", ds=None, seconds=float("nan")):
        self.curves, self.status, self.ds, self.seconds = curves, status, ds, seconds

    @property
    def ok(self):
        return self.status == "ok"

    def __repr__(self):
        return f"Outcome(status={self.status!r})"


def run_granlog(solver, rho0, times, *, gamma=1.0, D=1.0, law="exponential", name=None,
                profiles=False, **scene_fields):
    """Run one granlog solver on the initial profile ``rho0`` at ``times``.

    Parameters
    ----------
    solver : {"map", "ode", "meanfield", "asymptotic"}
        granlog solver.
    rho0 : array_like, shape (L,)
        Initial densities (one seed).
    times : array_like
        Output times (integers for the map).
    gamma, D, law : model parameters.
    name : str, optional
        Label of the curves (default ``"granlog <solver>"``).
    profiles : bool
        Ask for rho(time, z) (map and ode only).
    **scene_fields
        Further Scene fields (rtol, atol, meanfield_prefactor, ...).

    Returns
    -------
    Outcome
        ``curves`` in the lattice convention, or None with the reason in ``status``.
    """
    try:
        import granlog  # noqa: PLC0415

        Scene, run = granlog.Scene, granlog.run
    except (ImportError, AttributeError) as exc:
        return Outcome(status=f"not available ({exc})")
    rho0 = np.asarray(rho0, dtype=np.float64)
    label = name or f"granlog {solver}"
    t0 = _time.perf_counter()
    try:
        scene = Scene(L=rho0.size, gamma=gamma, D=D, mobility=law, initial=rho0, seeds=1,
                      times=[float(t) for t in times], solver=solver, profiles=profiles,
                      **scene_fields)
        ds = run(scene)
    except NotImplementedError as exc:
        return Outcome(status=f"not available ({exc})")
    except Exception as exc:  # noqa: BLE001 (reported, and counted as a failure)
        return Outcome(status=f"failed: {type(exc).__name__}: {exc}")
    seconds = _time.perf_counter() - t0
    sel = ds.isel(seed=0)
    mass = float(sel["mass"].values)
    rho = sel["rho"].values if "rho" in sel else None
    info = {"seconds": seconds, "solver": str(ds.attrs.get("solver", solver))}
    for key in ("ode_steps", "ode_rejected"):
        if key in sel:
            info[key] = int(sel[key].values)
    curves = Curves(
        name=label,
        time=np.asarray(ds["time"].values, dtype=np.float64),
        density=np.asarray(sel["density"].values, dtype=np.float64),
        H=np.asarray(sel["H"].values, dtype=np.float64) if "H" in sel else None,
        mass=np.full(ds.sizes["time"], mass),
        interface=np.asarray(sel["interface"].values, dtype=np.float64)
        if "interface" in sel else None,
        gap=np.asarray(sel["gap"].values, dtype=np.float64) if "gap" in sel else None,
        rho=rho, dz=1.0, convention="lattice", info=info)
    if rho is not None:
        # mass as a function of time, to check conservation the same way for every solve
        curves.mass = rho.sum(axis=-1)
    return Outcome(curves=curves, ds=ds, seconds=seconds)


def granlog_knight(ds, *, t_min=None, t_max=None):
    """granlog's own Eq. (1) fit of a run, or None when ``granlog.fit_knight`` is missing.

    Returns
    -------
    dict or None or str
        ``{"value": {...}, "stderr": {...}, "success": bool, "message": str}``;
        a string when the fit raised.
    """
    try:
        from granlog import fit_knight  # noqa: PLC0415
    except ImportError:
        return None
    try:
        fit = fit_knight(ds, t_min=t_min, t_max=t_max)
    except Exception as exc:  # noqa: BLE001
        return f"failed: {type(exc).__name__}: {exc}"
    fs = fit.isel(seed=0)
    params = [str(p) for p in fit["param"].values]
    value = {p: float(fs["value"].sel(param=p)) for p in params}
    stderr = {p: float(fs["stderr"].sel(param=p)) for p in params}
    return {"value": value, "stderr": stderr, "success": bool(fs["success"].values),
            "message": str(fs["message"].values) if "message" in fs else ""}
