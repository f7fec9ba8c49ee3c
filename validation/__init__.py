"""granlog's validation suite: an independent check of the model at every level.

Installed as ``granlog_validation`` (the folder ``validation/`` of the repository; its
modules import one another relatively). It shares no code with granlog's kernels or
solvers; it calls granlog only through its public API
(:mod:`granlog_validation.granlog_bridge`), and its command-line options are those of
``granlog validate`` (:mod:`granlog.commands.validate`).

Modules
-------
model           the flux of Eq. (7) on a grid of spacing dz, its exact Jacobian, observables
reference       a tight ``solve_ivp`` solve of Eq. (9) / semi-discrete Eq. (6); a numpy map
fipy_model      the FiPy finite-volume solve of Eq. (6) (implicit Euler, Picard sweeps)
continuum       the dz -> 0 grid sequence, Richardson extrapolation, monotonicity
meanfield       Eq. (23) with prefactor k, Eqs. (28) and (30)
knight          fits of Eq. (1)
study_fipy, compare, study_continuum   the three studies
runner, report, plots                  ``python -m granlog_validation`` and its report

Run ``python -m granlog_validation --quick -o DIR`` or ``granlog validate``; see
docs/validation.md.
"""

__all__ = []
