"""The study's criteria: motion-free time, criteria 1 and 2, convergence, one run's row.

- **criterion 1**: mean absolute error between the predicted observations
  ``B x_hat(t)`` (from the pose predicted for time ``t``, ``R`` projected to
  SO(3)) and the measured ``y(t)``, over the MFT, point rows only (mm; the
  orientation-vector rows are in another unit and are reported apart as
  ``crit1_mae_vectors``); NaN entries are ignored;
- **criterion 2**: the standard deviation of the estimates about their own
  mean within each MFT segment, averaged over segments: for the translation
  the RMS over x, y, z of the per-axis standard deviations (mm), for the
  rotation the same over the three components of the rotation vector of
  ``R_mean^T R_hat`` (deg), ``R_mean`` the segment's mean rotation;
- **pose error during motion**: mean rotation angle of ``R^T R_hat`` (deg) and
  mean ``|d - d_hat|`` (mm) against the truth over the moving samples;
- **convergence time**: after each movement, the time until the estimate stays
  within ``convergence_tol_mm`` and ``convergence_tol_deg`` of the pose a
  noise-free tracker would report (see :func:`noise_free_poses`) for the rest
  of that still period; the error vector is first smoothed with a centred
  moving average of ``convergence_smooth_s``; the median over movements
  (``inf`` if an estimator does not converge before the next movement).

The MFT (:func:`segment_motion`): samples where the *true* motion is still
(angular speed below ``still_deg_per_s`` and translational speed below
``still_mm_per_s``), still runs shorter than ``min_still_s`` being counted as
part of the movement around them (a pause at the top of a nod is not MFT),
excluding the first ``settle_s`` after each movement ends and everything before
``warmup_s``. For a replayed real recording, whose "truth" carries the
recording's own noise, ``speed_smooth_s`` and ``noise_floor_factor`` make the
stillness test robust (:mod:`mrisim.motion.stillness`); both 0 (the default) is the
noise-free rule.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mrisim.experiments.study.spec import CriteriaSpec, EstimatorVariant
from mrisim.geometry.so3 import project_to_so3
from mrisim.motion.stillness import centred_mean, still_mask
from mrisim.run.metrics import pose_errors
from mrisim.tracker.model import TrackerConfig, reported_observations
from mrisim.tracker.samples import TrackerSetup, observation_matrix

__all__ = [
    "Segmentation",
    "ScoredTrace",
    "Estimates",
    "segment_motion",
    "segmentation_from_masks",
    "predicted_observations",
    "criterion1_mae",
    "criterion2_std",
    "noise_free_poses",
    "convergence_times",
    "CriteriaRow",
    "criteria_row",
]

#: What tracking returns: rotations (n, 3, 3), translations (n, 3) mm, step times (n,) ms.
Estimates = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


@dataclass(frozen=True)
class Segmentation:
    """Movements and motion-free time of a true trajectory.

    Attributes
    ----------
    moving : ndarray of bool, shape (n,)
        True where the head moves (short still runs included).
    mft : ndarray of bool, shape (n,)
        The motion-free time that the criteria use.
    movements : list of (int, int)
        ``[first, stop)`` sample indices of each movement.
    still_after : list of (int, int)
        ``[first, stop)`` of the still run after each movement (empty, ``first
        == stop == n``, if the trace ends moving).
    mft_segments : list of (int, int)
        ``[first, stop)`` of each contiguous MFT run.
    """

    moving: NDArray[np.bool_]
    mft: NDArray[np.bool_]
    movements: list[tuple[int, int]]
    still_after: list[tuple[int, int]]
    mft_segments: list[tuple[int, int]]


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """``[first, stop)`` of each run of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def segment_motion(
    times_s: NDArray[np.float64],
    rotations: NDArray[np.float64],
    translations_mm: NDArray[np.float64],
    criteria: CriteriaSpec,
) -> Segmentation:
    """Movements and MFT of a true trajectory (see the module docstring).

    A sample is still when both intervals next to it have an angular speed
    below ``still_deg_per_s`` and a translational speed below
    ``still_mm_per_s`` (:func:`mrisim.motion.stillness.still_mask`; with
    ``speed_smooth_s`` and ``noise_floor_factor`` the speeds are those of the
    smoothed poses and the thresholds rise to the recording's noise floor,
    for real recordings). Still runs shorter than ``min_still_s`` (measured as
    ``t[last] - t[first]``) count as moving. The MFT is the still samples at
    least ``settle_s`` after the last moving sample before them and not before
    ``warmup_s``.
    """
    t = np.asarray(times_s, dtype=np.float64)
    still = still_mask(
        t,
        rotations,
        translations_mm,
        still_deg_per_s=criteria.still_deg_per_s,
        still_mm_per_s=criteria.still_mm_per_s,
        smooth_s=criteria.speed_smooth_s,
        noise_factor=criteria.noise_floor_factor,
    )
    for a, b in _runs(still):
        if t[b - 1] - t[a] < criteria.min_still_s - 1e-9:
            still[a:b] = False
    moving = ~still
    # time since the last moving sample (inf before the first movement)
    last_moving_t = np.where(moving, t, -np.inf)
    last_moving_t = np.maximum.accumulate(last_moving_t)
    since = t - last_moving_t
    mft = still & (since >= criteria.settle_s - 1e-9) & (t >= criteria.warmup_s - 1e-9)
    return segmentation_from_masks(moving, mft)


def segmentation_from_masks(moving: NDArray[np.bool_], mft: NDArray[np.bool_]) -> Segmentation:
    """The runs of a moving mask and an MFT mask."""
    movements = _runs(moving)
    still_after = []
    for _, stop in movements:
        nxt = np.flatnonzero(moving[stop:])
        still_after.append((stop, stop + int(nxt[0]) if nxt.size else moving.size))
    return Segmentation(moving, mft, movements, still_after, _runs(mft))


def predicted_observations(
    rotations: NDArray[np.float64], translations_mm: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``B x`` for each pose, ``x = [vec(R) column-major; d]``; shape (n, 3N + 3M)."""
    n = rotations.shape[0]
    x = np.concatenate([rotations.transpose(0, 2, 1).reshape(n, 9), translations_mm], axis=1)
    return x @ np.asarray(b).T


def criterion1_mae(
    predicted: NDArray[np.float64], measured: NDArray[np.float64], mask: NDArray[np.bool_]
) -> float:
    """Mean of ``|predicted - measured|`` over the masked samples and given rows, NaN ignored."""
    diff = np.abs(predicted[mask] - measured[mask])
    ok = np.isfinite(diff)
    return float(diff[ok].mean()) if ok.any() else math.nan


def _rotvec_about_mean_deg(rotations: NDArray[np.float64]) -> NDArray[np.float64]:
    mean = Rotation.from_matrix(rotations).mean()
    return np.degrees((mean.inv() * Rotation.from_matrix(rotations)).as_rotvec())


def criterion2_std(
    rotations: NDArray[np.float64],
    translations_mm: NDArray[np.float64],
    segments: Sequence[tuple[int, int]],
) -> tuple[float, float]:
    """Spread of the estimates about their own mean in each segment, averaged over segments.

    Returns
    -------
    std_mm : float
        Mean over segments of ``sqrt(mean over x, y, z of var(d_axis))`` (mm),
        the variance about the segment's mean (``ddof = 0``).
    std_deg : float
        The same for the rotation vector of ``R_mean^T R_hat`` (deg), with
        ``R_mean`` the segment's chordal mean rotation.
    """
    mm, deg = [], []
    for a, b in segments:
        if b - a < 2:
            continue
        mm.append(np.sqrt(np.mean(np.var(translations_mm[a:b], axis=0))))
        deg.append(np.sqrt(np.mean(np.var(_rotvec_about_mean_deg(rotations[a:b]), axis=0))))
    if not mm:
        return math.nan, math.nan
    return float(np.mean(mm)), float(np.mean(deg))


def noise_free_poses(
    rot_true: NDArray[np.float64],
    d_true_mm: NDArray[np.float64],
    config: TrackerConfig,
    setup: TrackerSetup,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The pose a noise-free tracker would report with the estimators' reference.

    The reference ``P0, V0`` is the first (noisy) measurement by default, so
    even noise-free measurements ``B_true x`` fit, through the estimators'
    ``B`` (weighted least squares, ``R`` projected to SO(3)), a pose a little
    off the truth (about the first sample's noise). Every estimator converges
    to this pose at best; convergence is measured against it.
    """
    n = rot_true.shape[0]
    if config.calibration.is_identity:
        b_true = observation_matrix(config.points_mm, config.vectors)
        clean = predicted_observations(rot_true, d_true_mm, b_true)
    else:  # what the tracker reports: E (R P0 + d), E_R R V0
        clean = reported_observations(rot_true, d_true_mm, config)
    w = 1.0 / setup.noise_sigma
    x = (clean * w) @ np.linalg.pinv(setup.observation_matrix * w[:, None]).T
    rots = np.stack([project_to_so3(xi[:9].reshape(3, 3, order="F")) for xi in x])
    return rots.reshape(n, 3, 3), x[:, 9:].copy()


def convergence_times(
    times_s: NDArray[np.float64],
    rot_ref: NDArray[np.float64],
    d_ref_mm: NDArray[np.float64],
    rot_hat: NDArray[np.float64],
    d_hat_mm: NDArray[np.float64],
    seg: Segmentation,
    criteria: CriteriaSpec,
) -> list[float]:
    """Convergence time after each movement (s), ``inf`` where it never converges.

    For the still run after each movement, the error vectors (``d_hat - d_ref``
    in mm and the rotation vector of ``R_ref^T R_hat`` in deg) are smoothed by
    a centred moving average of ``convergence_smooth_s`` within the run; the
    estimate has converged at the first sample from which the smoothed error
    norms stay within the tolerances to the run's end. The time is counted
    from the run's first sample (the movement's end). A movement that runs to
    the end of the trace has no still run and no convergence time.
    """
    period = float(np.median(np.diff(times_s))) if times_s.size > 1 else 1.0
    width = max(1, int(round(criteria.convergence_smooth_s / period)) | 1)
    out = []
    for a, b in seg.still_after:
        if b <= a:
            continue
        rel = np.einsum("nji,njk->nik", rot_ref[a:b], rot_hat[a:b])
        e_rot = np.degrees(Rotation.from_matrix(rel).as_rotvec())
        e_tr = d_hat_mm[a:b] - d_ref_mm[a:b]
        e_rot = centred_mean(e_rot, width)
        e_tr = centred_mean(e_tr, width)
        ok = (np.linalg.norm(e_rot, axis=1) <= criteria.convergence_tol_deg) & (
            np.linalg.norm(e_tr, axis=1) <= criteria.convergence_tol_mm
        )
        if not ok[-1]:
            out.append(math.inf)
            continue
        bad = np.flatnonzero(~ok)
        first = a + (int(bad[-1]) + 1 if bad.size else 0)
        out.append(float(times_s[first] - times_s[a]))
    return out


# --------------------------------------------------------------------------- one run's row


class ScoredTrace(Protocol):
    """What the criteria compare a run's estimates with: a trace at its scored times."""

    @property
    def name(self) -> str: ...
    @property
    def setup(self) -> TrackerSetup: ...
    @property
    def t_s(self) -> NDArray[np.float64]: ...
    @property
    def y(self) -> NDArray[np.float64]: ...
    @property
    def rot_true(self) -> NDArray[np.float64]: ...
    @property
    def d_true_mm(self) -> NDArray[np.float64]: ...
    @property
    def rot_ref(self) -> NDArray[np.float64]: ...
    @property
    def d_ref_mm(self) -> NDArray[np.float64]: ...
    @property
    def seg(self) -> Segmentation: ...


@dataclass(frozen=True)
class CriteriaRow:
    """The criteria of one variant on one trace: a row of ``criteria.csv`` plus JSON extras.

    The fields up to ``step_median_ms`` are the CSV's columns
    (:data:`~mrisim.experiments.study.report.CRITERIA_COLUMNS`), in order; the
    rest go to ``criteria.json`` only.
    """

    trace: str
    estimator: str
    param: str
    value: int | float | None
    crit1_mae_mm: float
    crit2_std_mm: float
    crit2_std_deg: float
    motion_rot_err_deg: float
    motion_trans_err_mm: float
    convergence_s: float
    step_median_ms: float
    # extras, JSON only
    crit1_mae_vectors: float
    convergence_each_s: list[float]
    mft_rot_err_deg: float
    mft_trans_err_mm: float
    predict_every: int
    n_scored: int

    def as_dict(self) -> dict[str, Any]:
        """The row as a mapping of column -> value, in field order (what the reports read)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def criteria_row(
    trace: ScoredTrace, variant: EstimatorVariant, estimates: Estimates, criteria: CriteriaSpec
) -> CriteriaRow:
    """The criteria of one variant on one trace, as a row of ``criteria.csv`` (plus extras).

    ``trace`` is the trace as the variant was scored (every
    ``predict_every``-th sample); ``estimates`` are the predictions at its times.
    """
    rot_hat, d_hat, step_ms = estimates
    n_point_rows = 3 * trace.setup.n_points
    pred = predicted_observations(rot_hat, d_hat, trace.setup.observation_matrix)
    seg = trace.seg
    std_mm, std_deg = criterion2_std(rot_hat, d_hat, seg.mft_segments)
    rot_err, tr_err = pose_errors(rot_hat, d_hat, trace.rot_true, trace.d_true_mm)
    conv = convergence_times(
        trace.t_s, trace.rot_ref, trace.d_ref_mm, rot_hat, d_hat, seg, criteria
    )
    moving = seg.moving
    return CriteriaRow(
        trace=trace.name,
        estimator=variant.label,
        param=variant.param,
        value=variant.value,
        crit1_mae_mm=criterion1_mae(pred[:, :n_point_rows], trace.y[:, :n_point_rows], seg.mft),
        crit2_std_mm=std_mm,
        crit2_std_deg=std_deg,
        motion_rot_err_deg=float(rot_err[moving].mean()) if moving.any() else math.nan,
        motion_trans_err_mm=float(tr_err[moving].mean()) if moving.any() else math.nan,
        convergence_s=float(np.median(conv)) if conv else math.nan,
        step_median_ms=float(np.median(step_ms)),
        crit1_mae_vectors=criterion1_mae(
            pred[:, n_point_rows:], trace.y[:, n_point_rows:], seg.mft
        ),
        convergence_each_s=conv,
        mft_rot_err_deg=float(rot_err[seg.mft].mean()) if seg.mft.any() else math.nan,
        mft_trans_err_mm=float(tr_err[seg.mft].mean()) if seg.mft.any() else math.nan,
        predict_every=variant.predict_every,
        n_scored=int(trace.t_s.size),
    )
