"""The per-spoke prospective-correction loop.

For each spoke, in acquisition order, the loop hands the estimator every
tracker sample that has arrived by the spoke's time, asks it for the pose it
expects then, updates the FOV with that pose and records the spoke
analytically from the phantom under the residual motion (``shared/DESIGN.md``):

    s(k_nom) = exp(-i 2 pi (R_hat k_nom).(d - d_hat)) M(R^T R_hat k_nom).

The 2D image model uses the in-plane parts of the poses only: the angle
``theta = atan2(R[1, 0], R[0, 0])`` and ``d[:2]``. Through-plane motion is seen
by the tracker and estimated (it counts in the pose errors), but it does not
change the simulated 2D k-space.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from mrisim.estimators.base import Estimator
from mrisim.pose import Pose, in_plane_angle_rad
from mrisim.tracking import TrackerSample, TrackerSetup

__all__ = ["AcquisitionResult", "KSpaceModel", "SampleFeed", "spoke_signal", "acquire"]

# Arrival times are compared with spoke times computed in floating point.
_TIME_TOL_S = 1e-9


class KSpaceModel(Protocol):
    """Anything with an exact ``kspace(kx, ky)`` in cycles/mm (a phantom)."""

    def kspace(self, kx: NDArray[np.float64], ky: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Complex k-space values at the given coordinates."""
        ...


@dataclass(frozen=True)
class AcquisitionResult:
    """One estimator's acquisition.

    Attributes
    ----------
    label : str
        The estimator's name in the results.
    kspace : ndarray, shape (n_spokes, n_readout), complex
        Recorded spokes at their nominal coordinates.
    rotation_hat : ndarray, shape (n_spokes, 3, 3)
        Pose the FOV was updated with, per spoke.
    translation_hat_mm : ndarray, shape (n_spokes, 3)
        Translation the FOV was updated with, per spoke (mm).
    step_ms : ndarray, shape (n_spokes,)
        Wall time of the estimator's ``update`` calls and its ``predict`` for
        that spoke (ms).
    """

    label: str
    kspace: NDArray[np.complex128]
    rotation_hat: NDArray[np.float64]
    translation_hat_mm: NDArray[np.float64]
    step_ms: NDArray[np.float64]


class SampleFeed:
    """Feeds an estimator the way the scanner does: only what has arrived.

    Parameters
    ----------
    estimator : Estimator
        Reset here with ``setup``.
    setup : TrackerSetup
        Reference geometry, noise and timing.
    samples : sequence of TrackerSample
        All tracker samples, in time order.

    Notes
    -----
    :meth:`step` must be called with non-decreasing times. Before
    ``predict(t)`` the estimator gets, once each and in order, every sample
    whose ``arrival_s <= t`` (with 1e-9 s of tolerance for times computed in
    floating point). Nothing else reaches it: not the truth, not later samples.
    """

    def __init__(
        self, estimator: Estimator, setup: TrackerSetup, samples: Sequence[TrackerSample]
    ) -> None:
        self.estimator = estimator
        self._samples = samples
        self._arrivals = np.array([s.arrival_s for s in samples])
        self._next = 0
        estimator.reset(setup)

    def step(self, t_s: float) -> tuple[Pose, float]:
        """Deliver what has arrived by ``t_s``, then predict.

        Returns
        -------
        pose : Pose
            The estimator's prediction for ``t_s``.
        step_ms : float
            Wall time of the ``update`` calls and the ``predict`` (ms).
        """
        start = time.perf_counter()
        while self._next < len(self._samples) and self._arrivals[self._next] <= t_s + _TIME_TOL_S:
            self.estimator.update(self._samples[self._next])
            self._next += 1
        pose = self.estimator.predict(t_s)
        return pose, (time.perf_counter() - start) * 1e3


def _rot2(angle_rad: float) -> NDArray[np.float64]:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s], [s, c]])


def spoke_signal(
    phantom: KSpaceModel,
    kx_nom: NDArray[np.float64],
    ky_nom: NDArray[np.float64],
    true_pose: Pose,
    estimated_pose: Pose,
) -> NDArray[np.complex128]:
    """Signal of one spoke recorded with FOV update ``estimated_pose``.

    Parameters
    ----------
    phantom : KSpaceModel
        Object at the reference pose, with closed-form k-space.
    kx_nom, ky_nom : ndarray
        Nominal k-space coordinates of the spoke (cycles/mm).
    true_pose, estimated_pose : Pose
        The object's pose and the pose the scanner corrects for.

    Returns
    -------
    ndarray, complex
        ``exp(-i 2 pi k_phys.(d - d_hat)) M(R^T k_phys)`` with ``k_phys =
        R_hat k_nom``, in-plane parts only.
    """
    k_nom = np.stack([np.ravel(kx_nom), np.ravel(ky_nom)])
    k_phys = _rot2(estimated_pose.in_plane_angle_rad) @ k_nom
    k_obj = _rot2(-true_pose.in_plane_angle_rad) @ k_phys
    residual_mm = true_pose.in_plane_translation_mm - estimated_pose.in_plane_translation_mm
    phase = np.exp(-2j * np.pi * (residual_mm @ k_phys))
    values = phase * phantom.kspace(k_obj[0], k_obj[1])
    return values.reshape(np.shape(kx_nom))


def acquire(
    phantom: KSpaceModel,
    kx_nom: NDArray[np.float64],
    ky_nom: NDArray[np.float64],
    spoke_times_s: NDArray[np.float64],
    true_rotations: NDArray[np.float64],
    true_translations_mm: NDArray[np.float64],
    estimator: Estimator,
    setup: TrackerSetup,
    samples: Sequence[TrackerSample],
    *,
    label: str,
    progress: bool = False,
) -> AcquisitionResult:
    """Run the prospective loop for one estimator.

    Parameters
    ----------
    phantom : KSpaceModel
        The object.
    kx_nom, ky_nom : ndarray, shape (n_spokes, n_readout)
        Nominal spokes in acquisition order (cycles/mm).
    spoke_times_s : ndarray, shape (n_spokes,)
        Time of each spoke (s).
    true_rotations, true_translations_mm : ndarray
        Ground truth at the spoke times, (n_spokes, 3, 3) and (n_spokes, 3).
    estimator : Estimator
        Reset here with ``setup``; fed only the samples whose arrival time is
        not after the spoke's time, each once, in time order.
    setup : TrackerSetup
        Reference geometry, noise and timing.
    samples : sequence of TrackerSample
        All tracker samples, in time order.
    label : str
        Name for the results and the progress bar.
    progress : bool
        Show a progress bar.

    Returns
    -------
    AcquisitionResult
    """
    n_spokes = kx_nom.shape[0]
    kspace = np.empty(kx_nom.shape, dtype=np.complex128)
    rot_hat = np.empty((n_spokes, 3, 3))
    d_hat = np.empty((n_spokes, 3))
    step_ms = np.empty(n_spokes)
    feed = SampleFeed(estimator, setup, samples)
    spokes = tqdm(range(n_spokes), desc=label, unit="spoke", disable=not progress, leave=False)
    for s in spokes:
        pose_hat, step_ms[s] = feed.step(float(spoke_times_s[s]))
        _check_pose(pose_hat, label, s)
        rot_hat[s] = pose_hat.rotation
        d_hat[s] = pose_hat.translation_mm
        true_pose = Pose(true_rotations[s], true_translations_mm[s])
        kspace[s] = spoke_signal(phantom, kx_nom[s], ky_nom[s], true_pose, pose_hat)
    return AcquisitionResult(label, kspace, rot_hat, d_hat, step_ms)


def _check_pose(pose: Pose, label: str, spoke: int) -> None:
    r = pose.rotation
    ok = (
        np.all(np.isfinite(r))
        and np.all(np.isfinite(pose.translation_mm))
        and np.allclose(r.T @ r, np.eye(3), atol=1e-6)
        and np.linalg.det(r) > 0
    )
    if not ok:
        raise RuntimeError(
            f"estimator {label!r} returned an invalid pose at spoke {spoke} "
            f"(rotation must be in SO(3) and finite); angle {in_plane_angle_rad(r):.3g} rad"
        )
