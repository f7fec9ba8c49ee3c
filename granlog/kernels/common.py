"""Pieces shared by the compiled kernels: mobility-law codes and the interface scan."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba as nb

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

__all__ = ["EXPONENTIAL", "FERMI", "LAW_CODES", "interface_gap"]

#: Integer codes of the mobility laws inside compiled code.
EXPONENTIAL = 0
FERMI = 1
#: Mobility name -> code.
LAW_CODES = {"exponential": EXPONENTIAL, "fermi": FERMI}


@nb.njit(cache=True, nogil=True, error_model="numpy")
def interface_gap(y: NDArray[np.float64], threshold: float) -> tuple[int, float]:
    """Interface b (top-most site with y > threshold, 1-based; 0 if none) and its gap.

    The gap is the density jump y(b) - y(b + 1) at the interface (y(L + 1) = 0, the
    top wall); both are 0 for an empty profile.
    """
    L = y.shape[0]
    b = 0
    for i in range(L - 1, -1, -1):
        if y[i] > threshold:
            b = i + 1
            break
    if b == 0:
        return 0, 0.0
    above = y[b] if b < L else 0.0
    return b, y[b - 1] - above
