"""granlog: the Peng-Ohta lattice model of granular compaction under tapping.

Simulate the model at four levels (the map Eq. (10), the lattice equation Eq. (9),
the mean-field Eq. (23), the asymptotic law Eq. (30)), label the results as xarray
Datasets, fit the Knight law Eq. (1) and the profile law Eq. (13), archive as NetCDF.
"""

__version__ = "0.1.0"

from ._validate import SceneError
from .archive import ArchiveError, open_archive, to_netcdf
from .fit import FitError, ensemble_summary, fit_knight, fit_profile
from .fit.compare import compare_laws
from .mobility import flux, mobility, stability_bound
from .run import run
from .scene import Scene
from .solvers import SolverFailure, UnstableRunError, get_solver

__all__ = [
    "__version__",
    "Scene",
    "SceneError",
    "run",
    "to_netcdf",
    "open_archive",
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
]
