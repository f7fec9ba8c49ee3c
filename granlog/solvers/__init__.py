"""Solvers of the model at its four levels; each returns a :class:`SolverResult`.

A solver is a function ``solve(scene, rho0, times, *, progress=None) -> SolverResult``
where ``rho0`` has shape (n_seeds, L) and ``times`` are the output times relative to
the origin; ``progress(dt)``, when given, is called with the model time advanced since
its last call (the bar of :func:`granlog.run` counts model time). Modules are imported
only when their solver is used.
"""

from __future__ import annotations

import importlib

from .base import SolverFailure, SolverResult, UnstableRunError

__all__ = ["get_solver", "SolverResult", "UnstableRunError", "SolverFailure", "REGISTRY"]

#: solver name -> "module:function"
REGISTRY = {
    "map": "granlog.solvers.map:solve_map",
    "ode": "granlog.solvers.ode:solve_ode",
    "meanfield": "granlog.solvers.meanfield:solve_meanfield",
    "asymptotic": "granlog.solvers.asymptotic:solve_asymptotic",
    "auto": "granlog.solvers.auto:solve_auto",
}


def get_solver(name):
    """Return the solve function of solver ``name``.

    Raises NotImplementedError when the solver's module is not part of this version.
    """
    target = REGISTRY[name]
    mod_name, func = target.split(":")
    try:
        mod = importlib.import_module(mod_name)
    except ModuleNotFoundError as exc:
        if exc.name == mod_name:
            raise NotImplementedError(f"solver = {name!r} is not implemented yet") from None
        raise
    return getattr(mod, func)
