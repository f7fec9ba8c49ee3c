"""granlog: the Peng-Ohta lattice model of granular compaction under tapping.

Simulate the model at four levels (the map Eq. (10), the lattice equation Eq. (9),
the mean-field Eq. (23), the asymptotic law Eq. (30)), label the results as xarray
Datasets, fit the Knight law Eq. (1) and the profile law Eq. (13), archive as NetCDF.

The public names below load on first use (``granlog.run`` imports the engine,
``granlog.fit_knight`` the fits and lmfit), so ``import granlog`` stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__

# the functions ``mobility`` and ``flux`` share names with modules (granlog.mobility):
# bind them now (numpy only), so that importing the module cannot hide the function
from .mobility import flux, mobility, stability_bound

#: public name -> module that defines it
_EXPORTS: dict[str, str] = {
    "Scene": "granlog.scene",
    "run": "granlog.api",
    "to_netcdf": "granlog.archive",
    "open_archive": "granlog.archive",
    "combine_runs": "granlog.runs",
    "get_solver": "granlog.solvers.base",
    "fit_knight": "granlog.fit.knight",
    "fit_profile": "granlog.fit.profile",
    "ensemble_summary": "granlog.fit.summary",
    "compare_laws": "granlog.fit.compare",
    "model_result": "granlog.fit.interop",
    "calibrate": "granlog.calibration.core",
    "calibration_result": "granlog.calibration.interop",
    "GranlogError": "granlog.errors",
    "SceneError": "granlog.errors",
    "ArchiveError": "granlog.errors",
    "OutputError": "granlog.errors",
    "FitError": "granlog.errors",
    "SolverError": "granlog.errors",
    "UnstableRunError": "granlog.errors",
    "SolverFailure": "granlog.errors",
    "ExecutionError": "granlog.errors",
}

__all__ = [
    "__version__",
    "Scene",
    "SceneError",
    "run",
    "to_netcdf",
    "open_archive",
    "combine_runs",
    "ArchiveError",
    "UnstableRunError",
    "SolverFailure",
    "get_solver",
    "flux",
    "mobility",
    "stability_bound",
    "fit_knight",
    "fit_profile",
    "ensemble_summary",
    "FitError",
    "compare_laws",
    "model_result",
    "calibrate",
    "calibration_result",
    "GranlogError",
    "SolverError",
    "ExecutionError",
    "OutputError",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'granlog' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # the names, for type checkers and IDEs
    from .api import run
    from .archive import open_archive, to_netcdf
    from .calibration.core import calibrate
    from .calibration.interop import calibration_result
    from .errors import (
        ArchiveError,
        ExecutionError,
        FitError,
        GranlogError,
        OutputError,
        SceneError,
        SolverError,
        SolverFailure,
        UnstableRunError,
    )
    from .fit.compare import compare_laws
    from .fit.interop import model_result
    from .fit.knight import fit_knight
    from .fit.profile import fit_profile
    from .fit.summary import ensemble_summary
    from .runs import combine_runs
    from .scene import Scene
    from .solvers.base import get_solver
