"""When are fitted parameters identified? One rule for every fit granlog reports.

A fit can converge and still not say anything about its parameters: the data fix only
a combination of them (a valley of equal chi-square), so a parameter's standard error
dwarfs its value, or two parameters move together (correlation +-1). granlog reports
such a fit with ``identified = False`` and ``success = False``, and says why:

- a standard error that is not finite, or larger than the magnitude of its value;
- a correlation between two parameters with magnitude above :data:`CORREL_MAX`;
- a parameter on (within a relative ``bound_tol`` of) one of its bounds.

The Knight fits (:func:`granlog.fit_knight`), the profile fits, the law comparison and
the calibration (:func:`granlog.calibrate`) all apply :func:`identification`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

__all__ = ["CORREL_MAX", "identification"]

#: Largest |correlation| of two parameters that still counts as identified.
CORREL_MAX = 0.9999


def identification(names: Sequence[str], value: npt.ArrayLike, stderr: npt.ArrayLike,
                   correl: npt.ArrayLike | None = None, *,
                   on_bound: Sequence[str] | Mapping[str, float] = (),
                   correl_max: float = CORREL_MAX) -> tuple[bool, list[str]]:
    """Whether the parameters of a converged fit are identified, and why not.

    Parameters
    ----------
    names : sequence of str
        Parameter names (in the order of ``value``).
    value, stderr : array_like, shape (n,)
        Best-fit values and standard errors.
    correl : array_like, shape (n, n), optional
        Correlation matrix (the diagonal is ignored; NaN entries count as unknown, not
        as a failure).
    on_bound : sequence of str, or mapping of str to float
        Names of the parameters that ended on a bound; a mapping name -> bound also
        names the bound in the reason (``"G = 1e-15 is on its bound 0"``).
    correl_max : float
        Largest accepted |correlation|.

    Returns
    -------
    identified : bool
    reasons : list of str
        One short reason per problem (empty when identified), e.g.
        ``"G: stderr 1.5e+07 > |value| 1695"`` or ``"correl(G, tau) = -1.0000"``.
    """
    v = np.asarray(value, dtype=np.float64).ravel()
    e = np.asarray(stderr, dtype=np.float64).ravel()
    reasons: list[str] = []
    for name, vi, ei in zip(names, v, e, strict=True):
        if not np.isfinite(ei):
            reasons.append(f"{name}: no finite standard error")
        elif ei > abs(vi):
            reasons.append(f"{name}: stderr {ei:.3g} > |value| {abs(vi):.4g}")
    if correl is not None:
        c = np.asarray(correl, dtype=np.float64)
        n = len(names)
        for i in range(n):
            for j in range(i + 1, n):
                if np.isfinite(c[i, j]) and abs(c[i, j]) > correl_max:
                    # 4 decimals, more when 4 would not show it above correl_max
                    text = f"{c[i, j]:+.4f}"
                    if not abs(float(text)) > correl_max:
                        text = f"{c[i, j]:+.6f}"
                    reasons.append(f"correl({names[i]}, {names[j]}) = {text}")
    if isinstance(on_bound, Mapping):
        where = dict(zip(names, v, strict=True))
        for name, bound in on_bound.items():
            reasons.append(f"{name} = {where[name]:.6g} is on its bound {bound:.6g}")
    else:
        for name in on_bound:
            reasons.append(f"{name}: on a bound")
    return not reasons, reasons
