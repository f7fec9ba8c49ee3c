"""Calibration: the lattice model itself fitted to a measured relaxation curve.

* :mod:`~granlog.calibration.spec`: what may be varied, default bounds, and the
  combinations no data can identify;
* :mod:`~granlog.calibration.inputs`: every argument checked before any work;
* :mod:`~granlog.calibration.curve`: the model curve, evaluated through the solver
  protocol (all seeds in one call, no Dataset per evaluation);
* :mod:`~granlog.calibration.core`: :func:`calibrate` itself.

See docs/calibration.md.
"""

from .core import calibrate, check_success
from .spec import CALIBRATION_SOLVERS, PARAMETERS

__all__ = ["calibrate", "check_success", "PARAMETERS", "CALIBRATION_SOLVERS"]
