"""Solvers of the model at its four levels, behind one interface (:mod:`.base`).

A solver is an object with ``solve(problem, progress=None) -> SolverResult``, where
:class:`~granlog.solvers.base.Problem` holds the start profiles (n_seeds, L), the output
times relative to the origin and every parameter. :func:`get_solver` returns the
registered solver of a name; modules are imported only when their solver is used.
"""

from __future__ import annotations

from ..errors import SolverError, SolverFailure, UnstableRunError
from .base import REGISTRY, Problem, Solver, SolverResult, get_solver, register_solver

__all__ = [
    "get_solver",
    "register_solver",
    "Problem",
    "Solver",
    "SolverResult",
    "SolverError",
    "UnstableRunError",
    "SolverFailure",
    "REGISTRY",
]
