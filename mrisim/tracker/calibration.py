"""The cross-calibration error between the tracker's frame and the scanner's.

A tracker reports in its own frame; the scanner converts the reports with a
calibrated tracker-to-scanner transform. When that calibration is off by a
rigid transform ``E = (E_R, E_t)`` (rotation about the scanner's isocentre,
then a shift), a point at ``p`` in the scanner frame is reported at
``E_R p + E_t``. For a head at pose ``(R, d)`` relative to the reference, the
pose the estimators can recover from the reports is therefore

    E T E^-1:   rotation E_R R E_R^T,   translation E_R d + (I - E_R R E_R^T) E_t,

zero at the reference pose and growing with the motion (Zahneisen, Keating
and Ernst, "Propagation of calibration errors in prospective motion
correction using external tracking", Magn Reson Med 72:381-388, 2014). The
estimators' reference geometry is taken from the reports, so it carries
``E`` too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["CalibrationError"]


def _identity() -> NDArray[np.float64]:
    return np.eye(3)


@dataclass(frozen=True)
class CalibrationError:
    """A fixed rigid transform between the reported and the scanner frame.

    Attributes
    ----------
    rotation : ndarray, shape (3, 3)
        ``E_R`` (a rotation).
    translation_mm : ndarray, shape (3,)
        ``E_t`` (mm).
    """

    rotation: NDArray[np.float64] = field(default_factory=_identity)
    translation_mm: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    @property
    def is_identity(self) -> bool:
        """Whether there is no error (reports are in the scanner frame)."""
        return bool(np.array_equal(self.rotation, np.eye(3)) and not np.any(self.translation_mm))

    def report_points(self, points_mm: NDArray[np.float64]) -> NDArray[np.float64]:
        """Where points ``(..., 3)`` in the scanner frame are reported: ``E_R p + E_t``."""
        return points_mm @ np.asarray(self.rotation).T + np.asarray(self.translation_mm)

    def report_vectors(self, vectors: NDArray[np.float64]) -> NDArray[np.float64]:
        """How directions ``(..., 3)`` are reported: ``E_R v``."""
        return vectors @ np.asarray(self.rotation).T
