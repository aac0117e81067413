"""Hybrid correction: the retrospective pass after a prospectively corrected scan.

After the scan every tracker sample is known, past and future, so the pose at
each spoke is re-estimated non-causally (the estimator's ``smooth``, or the
generic default, :mod:`mrisim.estimators.smoothing`), and each spoke's
residual motion (the re-estimate against the pose the FOV was updated with)
is corrected in the reconstruction: in-plane rotation by moving the spoke's
coordinates, in-plane shift by its phase, the density weights recomputed for
the moved spokes (:mod:`mrisim.recon.spoke_correction`). Residual through-plane
motion cannot be corrected this way and is reported.

**Only what the smoother's uncertainty supports** (:attr:`HybridOptions.correction`
``"shrink"``, the default). Each spoke's in-plane residual ``r = (theta, dx, dy)``
is tested against the covariance ``S`` the re-estimate has if the applied pose
was right: ``m^2 = r^T S^-1 r``, and the spoke is corrected by ``f r`` with the
positive-part shrinkage ``f = max(0, 1 - chi2 / m^2)`` (``chi2``,
:attr:`HybridOptions.shrink_chi2`, defaults to the 99 % quantile of a
chi-square with 3 degrees of freedom, 11.34): a residual within the smoother's
noise is not applied at all, a large one almost fully. ``S`` is that of one
tracker sample's unweighted rigid fit, ``(J^T J)^-1 J^T diag(sigma^2) J (J^T J)^-1``
(``J`` the observation ``B`` linearised in the small rotation and the shift,
``sigma`` the tracker's row noise, :attr:`TrackerSetup.noise_sigma`), carried to
``(theta, dx, dy)`` by the Jacobian of the FOV-frame residual: an upper bound
for a smoother that averages samples (the estimators' ``smooth`` returns no
covariance), so the rule errs towards not correcting. ``"full"`` applies every
residual as it is. An oracle's residual is zero: its hybrid image is its
prospective one, bit for bit.

Optionally (:attr:`HybridOptions.reacquire`) the scan goes on after its last
spoke: the spokes whose residual, estimated from the samples that have
arrived by then, exceeds a threshold are recorded again (the worst first, at
most ``max_spokes``, in their original order), one TR apart, with the same
estimator still running prospectively (the scanner's one recording,
:meth:`mrisim.scanner.scanner.Scanner.record`); each new recording replaces
the old one and gets fresh thermal noise. The pass then re-estimates every spoke from
all samples, the reacquisition's included.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.estimators.contract import Estimator, check_pose
from mrisim.estimators.feed import ARRIVAL_TOL_S
from mrisim.estimators.smoothing import smooth_static_fits
from mrisim.geometry.pose import RigidMotion
from mrisim.geometry.so3 import rotation_from_local, skew
from mrisim.recon.coil_combination import CoilCombiner
from mrisim.recon.nufft import Reconstructor
from mrisim.recon.spoke_correction import (
    SHRINK_CHI2,
    ResidualMotion,
    move_spokes,
    moved_density,
    residual_motion,
    supported_correction,
)
from mrisim.run.metrics import HybridMetrics, ImageScorer, pose_errors, summary
from mrisim.scanner.noise import ThermalNoise
from mrisim.scanner.prospective import AcquisitionResult, ProspectiveScan
from mrisim.scanner.scanner import Scanner
from mrisim.scanner.spoke_physics import SpokePhysics
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = [
    "HybridOptions",
    "ReacquireOptions",
    "HybridResult",
    "smooth_poses",
    "select_reacquisitions",
    "residual_covariance",
    "hybrid_pass",
]


@dataclass(frozen=True)
class ReacquireOptions:
    """Which spokes are reacquired at the end of the scan.

    Attributes
    ----------
    threshold_deg, threshold_mm : float or None
        A spoke is over when its residual rotation (deg) or translation (mm)
        exceeds one of these (None: that part is not looked at; not both None).
    max_spokes : int
        At most this many spokes, the worst first.
    """

    threshold_deg: float | None
    threshold_mm: float | None
    max_spokes: int


@dataclass(frozen=True)
class HybridOptions:
    """How the pass re-estimates the poses, and whether it reacquires.

    Attributes
    ----------
    smoother : {"estimator", "generic", "truth"}
        The estimator's own ``smooth`` where it has one (else the generic
        default), the generic default for all, or the true poses.
    generic_half_window_ms : float
        Half-width of the generic smoother's local fit (ms).
    reacquire : ReacquireOptions or None
        Reacquire the worst spokes; None: no reacquisition.
    correction : {"shrink", "full"}
        Correct each spoke only by what the smoother's uncertainty supports
        (module docstring), or by its whole residual.
    shrink_chi2 : float
        ``chi2`` of the shrinkage.
    """

    smoother: str = "estimator"
    generic_half_window_ms: float = 50.0
    reacquire: ReacquireOptions | None = None
    correction: str = "shrink"
    shrink_chi2: float = SHRINK_CHI2


@dataclass(frozen=True)
class HybridResult:
    """One estimator's hybrid correction.

    Attributes
    ----------
    image : ndarray, shape (n, n)
        The hybrid reconstruction.
    nrmse, ssim : float
        Against the gold standard.
    rotations, translations_mm : ndarray, (n_spokes, 3, 3) and (n_spokes, 3)
        The retrospective pose of every spoke (at its final recording's time).
    applied_rotations, applied_translations_mm : ndarray
        The pose the FOV had at each spoke's final recording.
    residual : ResidualMotion
        Between the two, per spoke.
    correction_factor : ndarray, shape (n_spokes,)
        ``f``: the fraction of each spoke's in-plane residual corrected (1 with ``full``).
    kx, ky : ndarray, shape (n_spokes, n_readout)
        The moved coordinates the hybrid image was reconstructed from.
    weights : ndarray, shape (n_spokes, n_readout)
        Their density weights.
    spoke_times_s : ndarray, shape (n_spokes,)
        Time of each spoke's final recording.
    reacquired : ndarray of int
        Indices of the reacquired spokes (empty without reacquisition).
    reacquisition : AcquisitionResult or None
        The reacquired recordings (noise-free, in the order of ``reacquired``).
    rot_err_deg, trans_err_mm : ndarray, shape (n_spokes,)
        Retrospective pose against the truth.
    added_scan_time_s : float
        Scan time the reacquired spokes added (s).
    smooth_ms, pass_ms : float
        Wall time of the smoothing and of the whole pass (ms), the
        reacquisition's recording excluded.
    smoother : str
        ``"estimator"``, ``"generic"`` or ``"truth"``.
    """

    image: NDArray
    nrmse: float
    ssim: float
    rotations: NDArray[np.float64]
    translations_mm: NDArray[np.float64]
    applied_rotations: NDArray[np.float64]
    applied_translations_mm: NDArray[np.float64]
    residual: ResidualMotion
    correction_factor: NDArray[np.float64]
    kx: NDArray[np.float64]
    ky: NDArray[np.float64]
    weights: NDArray[np.float64]
    spoke_times_s: NDArray[np.float64]
    reacquired: NDArray[np.int64]
    reacquisition: AcquisitionResult | None
    rot_err_deg: NDArray[np.float64]
    trans_err_mm: NDArray[np.float64]
    added_scan_time_s: float
    smooth_ms: float
    pass_ms: float
    smoother: str

    @property
    def correction_in_plane_deg(self) -> NDArray[np.float64]:
        """The in-plane rotation each spoke was corrected by (deg)."""
        return np.degrees(self.correction_factor * self.residual.in_plane_rad)

    @property
    def correction_shift_mm(self) -> NDArray[np.float64]:
        """The in-plane shift each spoke was corrected by (mm), (n_spokes, 2)."""
        return self.correction_factor[:, None] * self.residual.shift_mm[:, :2]

    def metrics(self) -> HybridMetrics:
        """The record for ``metrics.json``."""
        n = self.spoke_times_s.size
        tilt, shift = (
            summary(self.residual.through_plane_deg),
            summary(self.residual.through_plane_mm),
        )
        return HybridMetrics(
            nrmse=self.nrmse,
            ssim=self.ssim,
            rot_err_mean_deg=float(self.rot_err_deg.mean()),
            trans_err_mean_mm=float(self.trans_err_mm.mean()),
            through_plane_mean_deg=tilt["mean"],
            through_plane_max_deg=tilt["max"],
            through_plane_mean_mm=shift["mean"],
            through_plane_max_mm=shift["max"],
            reacquired_spokes=int(self.reacquired.size),
            added_scan_time_s=self.added_scan_time_s,
            smooth_ms_per_spoke=self.smooth_ms / n,
            pass_ms_per_spoke=self.pass_ms / n,
            smoother=self.smoother,
        )


def smooth_poses(
    estimator: Estimator,
    setup: TrackerSetup,
    samples: Sequence[TrackerSample],
    times_s: ArrayLike,
    *,
    options: HybridOptions,
    label: str,
    truth: RigidMotion | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
    """Non-causal poses at ``times_s``: rotations (n, 3, 3), translations (n, 3), which smoother.

    The estimator's ``smooth`` when it has one and ``options.smoother`` is
    ``"estimator"``; the true poses (``truth``) for ``"truth"``; otherwise
    the generic default with ``options.generic_half_window_ms``. Every pose is
    checked (:func:`~mrisim.estimators.contract.check_pose`).
    """
    times = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if options.smoother == "truth":
        if truth is None:
            raise ValueError(f"{label}: smoother 'truth' needs the true motion")
        rot, trans = truth.rotations_translations(times)
        return rot, trans, "truth"
    own = getattr(estimator, "smooth", None)
    if options.smoother == "estimator" and callable(own):
        poses, source = list(own(setup, samples, times)), "estimator"
    else:
        half = options.generic_half_window_ms / 1e3
        poses, source = smooth_static_fits(setup, samples, times, half_window_s=half), "generic"
    if len(poses) != times.size:
        raise ValueError(f"{label}: smooth returned {len(poses)} poses for {times.size} times")
    for k, pose in enumerate(poses):
        check_pose(pose, f"{label} (smooth)", k)
    rot = np.array([p.rotation for p in poses]).reshape(-1, 3, 3)
    trans = np.array([p.translation_mm for p in poses]).reshape(-1, 3)
    return rot, trans, source


def select_reacquisitions(residual: ResidualMotion, options: ReacquireOptions) -> NDArray[np.int64]:
    """Spokes whose residual exceeds a threshold: the worst ``max_spokes``, in index order.

    A spoke is over when its residual rotation exceeds ``threshold_deg`` or
    its residual translation ``threshold_mm``; "worst" is the largest ratio
    of residual to threshold.
    """
    ratios = []
    if options.threshold_deg is not None:
        ratios.append(residual.rotation_deg / options.threshold_deg)
    if options.threshold_mm is not None:
        ratios.append(residual.translation_mm / options.threshold_mm)
    worst = np.max(ratios, axis=0)
    over = np.flatnonzero(worst > 1.0)
    order = over[np.argsort(-worst[over], kind="stable")]
    return np.sort(order[: options.max_spokes]).astype(np.int64)


def _fit_covariance(setup: TrackerSetup) -> NDArray[np.float64]:
    """Covariance (6, 6) of one sample's unweighted rigid fit in (small rotation, shift)."""
    b = np.asarray(setup.observation_matrix)
    # d vec(R) / d omega for R = exp([omega]x) at the identity, column-major like B
    g = np.zeros((12, 6))
    for i in range(3):
        g[:9, i] = skew(np.eye(3)[i]).ravel(order="F")
    g[9:, 3:] = np.eye(3)
    j = b @ g
    pinv = np.linalg.pinv(j)
    sigma2 = np.asarray(setup.noise_sigma) ** 2
    return (pinv * sigma2[None, :]) @ pinv.T


def residual_covariance(
    physics: SpokePhysics,
    setup: TrackerSetup,
    applied_rotations: NDArray[np.float64],
    applied_translations_mm: NDArray[np.float64],
    rotations: NDArray[np.float64],
    translations_mm: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Covariance (n_spokes, 3, 3) of each spoke's in-plane residual (theta rad, dx, dy mm).

    One tracker sample's fit covariance (module docstring) carried through the
    Jacobian of :func:`~mrisim.recon.spoke_correction.residual_motion` with
    respect to the re-estimated pose, by central differences.
    """
    cov_pose = _fit_covariance(setup)
    n = rotations.shape[0]
    jac = np.empty((n, 3, 6))
    step = 1e-6
    for i in range(6):
        parts = []
        for sign in (1.0, -1.0):
            delta = np.zeros(6)
            delta[i] = sign * step
            rot = rotation_from_local(delta[:3], np.eye(3))[None] @ rotations
            res = residual_motion(
                physics,
                applied_rotations,
                applied_translations_mm,
                rot,
                translations_mm + delta[3:],
            )
            parts.append(np.column_stack([res.in_plane_rad, res.shift_mm[:, :2]]))
        jac[:, :, i] = (parts[0] - parts[1]) / (2 * step)
    return jac @ cov_pose @ jac.transpose(0, 2, 1)


def hybrid_pass(
    options: HybridOptions,
    scanner: Scanner,
    scan: ProspectiveScan,
    acquisition: AcquisitionResult,
    estimator: Estimator,
    *,
    setup: TrackerSetup,
    samples: Sequence[TrackerSample],
    truth: RigidMotion,
    reconstructor: Reconstructor,
    combiner: CoilCombiner,
    gold_image: NDArray,
    noise: ThermalNoise | None,
    noise_index: int,
    scorer: ImageScorer | None = None,
) -> HybridResult:
    """The retrospective pass for one estimator (module docstring).

    Parameters
    ----------
    options : HybridOptions
        Smoother and reacquisition.
    scanner : Scanner
        The run's scanner: its spokes, signal model and receive chain; the
        reacquired spokes are recorded by it, ``scanner.tr_s`` apart.
    scan : ProspectiveScan
        The estimator's scan, after its last spoke (reacquisition continues it).
    acquisition : AcquisitionResult
        Its prospective acquisition as recorded (poses applied per spoke;
        k-space with its thermal noise).
    estimator : Estimator
        Whose ``smooth`` re-estimates the poses.
    setup : TrackerSetup
        The tracker's reference geometry, noise and timing.
    samples : sequence of TrackerSample
        Every tracker sample, those after the last spoke included.
    truth : RigidMotion
        The true motion (for the ``truth`` smoother, the reacquired spokes and the scores).
    reconstructor : Reconstructor
        The run's reconstructor of the nominal spokes (its method, density and grid).
    combiner : CoilCombiner
        How the run combines its coils.
    gold_image : ndarray
        The gold standard the hybrid image is scored against.
    noise : ThermalNoise or None
        Thermal noise of the reacquired spokes (their own stream).
    noise_index : int
        The estimator's noise realisation.
    scorer : ImageScorer, optional
        Where the image is scored; default the whole FOV.
    """
    scorer = scorer or ImageScorer()
    start = time.perf_counter()
    label = acquisition.label
    if scanner.tr_s is None:
        raise ValueError(f"{label}: the hybrid pass needs the scanner's TR (Scanner.tr_s)")
    tr_s = scanner.tr_s
    applied_r = acquisition.rotation_hat.copy()
    applied_d = acquisition.translation_hat_mm.copy()
    times = scanner.spoke_times_s.copy()
    data = np.array(acquisition.kspace, dtype=np.complex128, copy=True)
    reacquired = np.zeros(0, dtype=np.int64)
    reacquisition = None
    smooth_ms = scanner_ms = 0.0
    smooth = {"options": options, "label": label, "truth": truth}
    if options.reacquire is not None:
        t_end = float(times[-1])
        arrived = [s for s in samples if s.arrival_s <= t_end + ARRIVAL_TOL_S]
        t0 = time.perf_counter()
        r_dec, d_dec, _ = smooth_poses(estimator, setup, arrived, times, **smooth)
        smooth_ms += (time.perf_counter() - t0) * 1e3
        decision = residual_motion(scanner.physics, applied_r, applied_d, r_dec, d_dec)
        reacquired = select_reacquisitions(decision, options.reacquire)
        if reacquired.size:
            t_scan = time.perf_counter()
            new_times = t_end + tr_s * np.arange(1, reacquired.size + 1)
            true_r, true_d = truth.rotations_translations(new_times)
            reacquisition = scanner.record(
                scan, true_r, true_d, spokes=reacquired, times_s=new_times
            )
            fresh = scanner.receive.add_noise(
                reacquisition.kspace,
                noise,
                noise_index,
                stream=1,
                n_slots=options.reacquire.max_spokes,
            )
            data[..., reacquired, :] = fresh
            applied_r[reacquired] = reacquisition.rotation_hat
            applied_d[reacquired] = reacquisition.translation_hat_mm
            times[reacquired] = new_times
            scanner_ms = (time.perf_counter() - t_scan) * 1e3
    t0 = time.perf_counter()
    rot, trans, source = smooth_poses(estimator, setup, samples, times, **smooth)
    smooth_ms += (time.perf_counter() - t0) * 1e3
    residual = residual_motion(scanner.physics, applied_r, applied_d, rot, trans)
    factor = np.ones(times.size)
    if options.correction == "shrink":
        cov = residual_covariance(scanner.physics, setup, applied_r, applied_d, rot, trans)
        factor = supported_correction(residual, cov, chi2=options.shrink_chi2)
    applied = replace(
        residual,
        in_plane_rad=factor * residual.in_plane_rad,
        shift_mm=factor[:, None] * residual.shift_mm,
    )
    if reacquired.size == 0 and not np.any(factor):  # nothing to correct: the scan's own image
        kx_m, ky_m = scanner.kx.copy(), scanner.ky.copy()
        weights = reconstructor.weights.reshape(kx_m.shape).copy()
        image = combiner.reconstruct(reconstructor, data)
    else:
        image, kx_m, ky_m, weights = _corrected_image(
            scanner, data, applied, reconstructor, combiner
        )
    pass_ms = (
        time.perf_counter() - start
    ) * 1e3 - scanner_ms  # the scanner's time is not the pass's
    true_r, true_d = truth.rotations_translations(times)
    rot_err, trans_err = pose_errors(rot, trans, true_r, true_d)
    return HybridResult(
        image=image,
        nrmse=scorer.nrmse(image, gold_image),
        ssim=scorer.ssim(image, gold_image),
        rotations=rot,
        translations_mm=trans,
        applied_rotations=applied_r,
        applied_translations_mm=applied_d,
        residual=residual,
        correction_factor=factor,
        kx=kx_m,
        ky=ky_m,
        weights=weights,
        spoke_times_s=times,
        reacquired=reacquired,
        reacquisition=reacquisition,
        rot_err_deg=rot_err,
        trans_err_mm=trans_err,
        added_scan_time_s=float(reacquired.size * tr_s),
        smooth_ms=smooth_ms,
        pass_ms=pass_ms,
        smoother=source,
    )


def _corrected_image(
    scanner: Scanner,
    data: NDArray[np.complex128],
    residual: ResidualMotion,
    reconstructor: Reconstructor,
    combiner: CoilCombiner,
) -> tuple[NDArray, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The image of the spokes moved by their residual: image, moved kx, ky, their weights."""
    kx_m, ky_m, corrected = move_spokes(scanner.kx, scanner.ky, data, residual)
    n, fov_mm = reconstructor.operator.n, reconstructor.operator.fov_mm
    weights = moved_density(
        scanner.kx,
        scanner.ky,
        kx_m,
        ky_m,
        reconstructor.weights,
        method=reconstructor.density,
        n=n,
        fov_mm=fov_mm,
    )
    moved = reconstructor.with_samples(kx_m, ky_m, weights=weights)
    return combiner.reconstruct(moved, corrected), kx_m, ky_m, weights
