"""The one signature of the Hankel window solvers, their outcome and the warm-start state.

Every window solver is a :class:`Solver`: a function

    solve(q, lo, hi, start, warm, options) -> SolverOutcome

of the scaled, reduced window problem of
:mod:`~mrisim.estimators.hankel.operators`,

    minimise || Hankel(z) ||_*   subject to   lo <= Q z_t <= hi (measured t),

so that :func:`~mrisim.estimators.hankel.window.solve_window` only prepares
the problem, looks the solver up in
:data:`~mrisim.estimators.hankel.window.SOLVERS` and, when it fails, hands
the window to the ADMM from the outcome's :attr:`SolverOutcome.handover`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from mrisim.estimators.hankel.admm_state import AdmmState

if TYPE_CHECKING:
    from mrisim.estimators.hankel.options import SolverOptions

__all__ = ["Solver", "SolverOutcome", "WarmStart"]


@dataclass(frozen=True)
class WarmStart:
    """What the next window needs from this one (reduced, scaled coordinates).

    Attributes
    ----------
    z : ndarray, shape (k, L)
        The last solution, aligned with the window it is for.
    scale : float
        Length scale ``z`` is expressed in (lengths were divided by it).
    n_measured : int
        Number of measured samples of that window.
    admm : AdmmState or None
        ADMM iterates, when the ADMM produced the solution.
    work : ndarray of int, shape (n, 3), or None
        Working set of the active-set solver (sample, row, side).
    fresh : int
        Trailing measured samples the state has not seen (after
        :meth:`shifted`): their entries of ``z`` are guesses.
    """

    z: NDArray[np.float64]
    scale: float
    n_measured: int
    admm: AdmmState | None = None
    work: NDArray[np.int64] | None = None
    fresh: int = 0

    def shifted(self, n: int = 1) -> WarmStart:
        """The state for a window ``n`` samples later (same w and horizon).

        Samples move ``n`` places earlier; the places at the end repeat the
        last sample (the old prediction becomes the guess of the sample it
        predicted). Working-set entries move with their samples.
        """
        if n == 0:
            return self
        n_samples = self.z.shape[1]
        src = np.minimum(np.arange(n_samples) + n, n_samples - 1)
        work = None
        if self.work is not None:
            work = self.work[self.work[:, 0] >= n].copy()
            work[:, 0] -= n
        return WarmStart(
            z=self.z[:, src],
            scale=self.scale,
            n_measured=self.n_measured,
            admm=None if self.admm is None else self.admm.shifted(n),
            work=work,
            fresh=min(self.fresh + n, self.n_measured),
        )

    @property
    def n_samples(self) -> int:
        """Window length L the state belongs to."""
        return int(self.z.shape[1])

    def rescaled(self, scale: float) -> WarmStart:
        """The state in units of ``scale`` instead of ``self.scale``."""
        if scale == self.scale:
            return self
        factor = self.scale / scale
        return WarmStart(
            z=self.z * factor,
            scale=scale,
            n_measured=self.n_measured,
            admm=None if self.admm is None else self.admm.rescaled(factor),
            work=self.work,
            fresh=self.fresh,
        )


@dataclass(frozen=True)
class SolverOutcome:
    """What a :class:`Solver` found.

    Attributes
    ----------
    z : ndarray, shape (k, L)
        The solution (scaled, reduced); the last iterate when not converged.
    iterations : int
        The solver's iterations (for the active-set solver, with those of the
        ADMM that started a cold window).
    converged : bool
        Whether the solver met its own tolerances.
    admm : AdmmState or None
        The ADMM's iterates when the ADMM produced ``z`` (the next window
        starts from them).
    work : ndarray of int, shape (n, 3), or None
        The active-set solver's working set at a converged ``z``.
    handover : WarmStart or None
        Where the ADMM starts when the solver failed (None: from ``start``).
    """

    z: NDArray[np.float64]
    iterations: int
    converged: bool
    admm: AdmmState | None = None
    work: NDArray[np.int64] | None = None
    handover: WarmStart | None = None


class Solver(Protocol):
    """A window solver of :data:`~mrisim.estimators.hankel.window.SOLVERS`."""

    def __call__(
        self,
        q: NDArray[np.float64],
        lo: NDArray[np.float64],
        hi: NDArray[np.float64],
        start: NDArray[np.float64],
        warm: WarmStart | None,
        options: SolverOptions,
    ) -> SolverOutcome:
        """Solve one window.

        Parameters
        ----------
        q : ndarray, shape (m, k)
            Orthonormal observation basis.
        lo, hi : ndarray, shape (m, n_meas)
            Bounds of ``Q z_t`` for the measured samples (scaled; -inf / +inf
            where an entry is missing).
        start : ndarray, shape (k, L)
            The measured samples' least-squares fits (feasible by the bound
            rule), the last one repeated over the horizon.
        warm : WarmStart or None
            The previous window's state, aligned with this window and in its
            scale; None for a cold window.
        options : SolverOptions
            Every solver's settings (a solver may start with another).

        Returns
        -------
        SolverOutcome
        """
        ...
