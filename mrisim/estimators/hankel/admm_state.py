"""The ADMM's iterates that warm-start the next window (:class:`AdmmState`).

Its own module so that the solver interface (:mod:`~mrisim.estimators.hankel.solver`),
which carries a state from one window to the next, and the ADMM
(:mod:`~mrisim.estimators.hankel.admm`), which makes it, share it without
importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from mrisim.estimators.hankel.operators import hankel_shape

__all__ = ["AdmmState"]


@dataclass(frozen=True)
class AdmmState:
    """Iterates of the ADMM, enough to warm-start a window.

    Attributes
    ----------
    z : ndarray, shape (k, L)
        Reduced trajectory (scaled).
    w : ndarray, shape (k, r, c)
        Input of the SVT step, ``J + Lambda/rho``.
    s : ndarray, shape (m, n_meas)
        Input of the box step, ``u + mu/rho_u``.
    rho : float
        Penalty of the Hankel split the state belongs to.
    """

    z: NDArray[np.float64]
    w: NDArray[np.float64]
    s: NDArray[np.float64]
    rho: float

    def shifted(self, n: int) -> AdmmState:
        """The state moved ``n`` samples later (oldest dropped, newest extrapolated).

        ``W`` moves along the Hankel anti-diagonals, so that entry ``(i, j)`` of
        the new matrix is an old entry of sample ``i + j + n``; samples past the
        old end repeat the last one.
        """
        if n == 0:
            return self
        k, n_samples = self.z.shape
        r, c = hankel_shape(n_samples)
        src = np.minimum(np.arange(n_samples) + n, n_samples - 1)
        # Entry (i, j) -> (i + n, j) while inside, else along the last row.
        ii = np.arange(r)[:, None] + n + np.zeros((1, c), dtype=int)
        jj = np.zeros((r, 1), dtype=int) + np.arange(c)[None, :]
        over = np.maximum(ii - (r - 1), 0)
        ii = ii - over
        jj = np.minimum(jj + over, c - 1)
        n_meas = self.s.shape[1]
        src_m = np.minimum(np.arange(n_meas) + n, n_meas - 1)
        return replace(self, z=self.z[:, src], w=self.w[:, ii, jj], s=self.s[:, src_m])

    def rescaled(self, factor: float) -> AdmmState:
        """The state for lengths multiplied by ``factor`` (duals are unitless)."""
        if factor == 1.0:
            return self
        return replace(
            self, z=self.z * factor, w=self.w * factor, s=self.s * factor, rho=self.rho / factor
        )
