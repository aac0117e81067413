"""Checks for estimator authors: :func:`check_estimator` tests the plug-in contract.

In the spirit of scikit-learn's ``check_estimator``: given a registered name,
an estimator class or an instance, it runs the estimator on generated tracker
data (a nod with a shift, noisy samples with missing entries and a stretch of
empty samples) and raises :class:`AssertionError` naming the first rule that
is broken. The rules are those of :mod:`mrisim.estimators.contract`, the
optional ``smooth`` included when the estimator has one::

    from mrisim.estimators import check_estimator
    check_estimator("hankel")
    check_estimator(MyEstimator)           # a class: built with its defaults
    check_estimator(MyEstimator(gain=2))   # an instance: reset between runs

The generated data are made here, in closed form, from the tracker's sample
types alone (:mod:`mrisim.tracker.samples`): this module needs neither the
motion models nor the tracker simulator. The estimators are fed by the one
feeding rule, :class:`~mrisim.estimators.feed.SampleFeed`. The test suite runs
it over every registered estimator; :mod:`mrisim.testing` re-exports it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from mrisim.estimators.contract import CONTRACT_METHODS, Estimator, InvalidPoseError, check_pose
from mrisim.estimators.feed import SampleFeed
from mrisim.estimators.spec import EstimatorSpec, build_estimator
from mrisim.geometry.pose import Pose, RigidMotion
from mrisim.geometry.so3 import rotation_angle_deg
from mrisim.tracker.samples import (
    TrackerSample,
    TrackerSetup,
    default_points_mm,
    default_vectors,
    observation_matrix,
)

__all__ = ["check_estimator", "generated_tracker_data", "NodShift", "TrackerData"]


@dataclass(frozen=True)
class NodShift:
    """A raised-cosine nod about an axis with a shift along the same cosine, in closed form.

    With ``s(t) = 0.5 (1 - cos(2 pi (t - onset_s) / duration_s))`` on ``[onset_s,
    onset_s + duration_s]`` and 0 outside, the pose at ``t`` is the rotation by
    ``amplitude_deg * s(t)`` about ``axis`` (normalised) and the translation
    ``translation_mm * s(t)``. Implements :class:`~mrisim.geometry.pose.RigidMotion`.
    """

    axis: tuple[float, float, float] = (0.3, 0.2, 1.0)
    amplitude_deg: float = 4.0
    onset_s: float = 0.05
    duration_s: float = 0.3
    translation_mm: tuple[float, float, float] = (2.0, -1.0, 0.5)

    def shape(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """The raised cosine ``s(t)`` (0 to 1 and back) at times ``t_s`` (n,)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64)).reshape(-1)
        u = t - self.onset_s
        inside = (u >= 0.0) & (u <= self.duration_s)
        return np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * u / self.duration_s)), 0.0)

    def rotations_translations(
        self, t_s: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Rotations (n, 3, 3) and translations (n, 3) in mm at times ``t_s`` (n,)."""
        s = self.shape(t_s)
        unit = np.asarray(self.axis, dtype=np.float64)
        unit = unit / np.linalg.norm(unit)
        rotvec = np.radians(self.amplitude_deg * s)[:, None] * unit[None, :]
        rot = Rotation.from_rotvec(rotvec).as_matrix().reshape(-1, 3, 3)
        return rot, s[:, None] * np.asarray(self.translation_mm, dtype=np.float64)[None, :]


@dataclass(frozen=True)
class TrackerData:
    """Generated input for the checks: truth, tracker set-up and samples."""

    motion: RigidMotion
    setup: TrackerSetup
    samples: list[TrackerSample]

    @property
    def period_s(self) -> float:
        """Tracker sample period (s)."""
        return self.setup.period_s


#: The generated tracker's sample period (s): one sample per 5 ms spoke (200 Hz).
PERIOD_S = 0.005

#: Noise of the generated points (mm) and vectors.
SIGMA_POINTS_MM, SIGMA_VECTORS = 0.1, 0.01

#: The generated samples that are missing entirely (the tracker lost the marker).
EMPTY_SAMPLES = range(40, 45)


def generated_tracker_data(
    *, n_samples: int = 90, dropout_probability: float = 0.05, seed: int = 0
) -> TrackerData:
    """A nod about an oblique axis with a shift, tracked at 200 Hz, with missing data.

    Four marker points and two orientation vectors
    (:func:`~mrisim.tracker.samples.default_points_mm`,
    :func:`~mrisim.tracker.samples.default_vectors`) follow :class:`NodShift`;
    each sample ``y = B x`` gets white Gaussian noise (0.1 mm on points, 0.01
    on vectors), one sample per :data:`PERIOD_S` from t = 0, arriving one
    period later (the latency). Entries go missing with
    ``dropout_probability`` (never in the first sample, the reference);
    samples 40 to 44 are missing entirely. The estimators' reference
    geometry is the first (noisy) measurement.
    """
    rng = np.random.default_rng(seed)
    motion = NodShift()
    p0, v0 = default_points_mm(), default_vectors()
    b = observation_matrix(p0, v0)
    taken_s = np.arange(n_samples) * PERIOD_S
    rot, d = motion.rotations_translations(taken_s)
    vec_r = rot.transpose(0, 2, 1).reshape(n_samples, 9)  # vec(R), column-major
    states = np.concatenate([vec_r, d], axis=1)  # x = [vec(R); d] of y = B x
    sigma = np.concatenate([np.full(p0.size, SIGMA_POINTS_MM), np.full(v0.size, SIGMA_VECTORS)])
    y = states @ b.T + rng.standard_normal((n_samples, b.shape[0])) * sigma
    if dropout_probability > 0:
        missing = rng.random(y.shape) < dropout_probability
        missing[0] = False
        y[missing] = np.nan
    y[[k for k in EMPTY_SAMPLES if k < n_samples]] = np.nan
    setup = TrackerSetup(
        points_mm=y[0, : p0.size].reshape(-1, 3).T,
        vectors=y[0, p0.size :].reshape(-1, 3).T,
        sigma_points_mm=SIGMA_POINTS_MM,
        sigma_vectors=SIGMA_VECTORS,
        period_s=PERIOD_S,
        latency_s=PERIOD_S,
    )
    samples = [
        TrackerSample(t_s=float(t), arrival_s=float(t + PERIOD_S), y=y[k])
        for k, t in enumerate(taken_s)
    ]
    return TrackerData(motion, setup, samples)


def _factory(
    estimator: str | type | Estimator, params: Mapping[str, Any] | None, truth: RigidMotion
) -> tuple[str, Callable[[], Estimator]]:
    """A label and a function that returns the estimator ready for ``reset``."""
    if isinstance(estimator, str):
        spec = EstimatorSpec.model_validate({"kind": estimator, "params": dict(params or {})})
        return spec.label, lambda: build_estimator(spec, truth=truth, where=spec.label)
    if isinstance(estimator, type):
        kwargs = dict(params or {})
        if getattr(estimator, "needs_truth", False):
            kwargs["truth"] = truth
        return estimator.__name__, lambda: estimator(**kwargs)
    if params:
        raise TypeError("params go with a name or a class, not with an instance")
    return type(estimator).__name__, lambda: estimator


def _fail(rule: str, label: str, detail: str) -> AssertionError:
    return AssertionError(f"{label}: {rule}: {detail}")


def _run(
    label: str,
    make: Callable[[], Estimator],
    data: TrackerData,
    *,
    extra_predicts: Sequence[float] = (),
    repeat_predict: bool = False,
    smooth_at: int | None = None,
) -> list[Pose]:
    """Predict one period after each sample's arrival; optionally ask more in between.

    ``smooth_at``: call ``smooth`` over every sample once, after that sample's prediction.
    """
    est = make()
    try:
        feed = SampleFeed(est, data.setup, data.samples)
    except ValueError as exc:
        raise _check_read_only(label, exc, "reset") from exc
    poses = []
    for s in range(len(data.samples)):
        t = data.samples[s].arrival_s
        try:
            pose, _ = feed.step(t)
            check_pose(pose, label, s)
            for dt in extra_predicts:  # other horizons, asked before the recorded one
                check_pose(est.predict(t + dt), label, s)
            if repeat_predict:
                again = est.predict(t)
                if not _same(pose, again):
                    raise _fail(
                        "predict does not change state",
                        label,
                        f"two predict({t:.3f}) calls in a row gave different poses at sample {s}",
                    )
        except InvalidPoseError as exc:
            raise _fail("poses are finite rigid poses", label, str(exc)) from None
        except ValueError as exc:
            raise _check_read_only(label, exc, "update or predict") from exc
        poses.append(pose)
        if smooth_at == s:
            _smoothed(label, est, data)
    return poses


def _smoothed(label: str, est: Estimator, data: TrackerData) -> list[Pose]:
    """``est.smooth`` over every sample at every sample time, its output checked."""
    times = np.array([s.t_s for s in data.samples])
    try:
        poses = list(est.smooth(data.setup, data.samples, times))  # type: ignore[attr-defined]
    except ValueError as exc:
        raise _check_read_only(label, exc, "smooth") from exc
    if len(poses) != times.size:
        raise _fail(
            "smooth gives one pose per time",
            label,
            f"{len(poses)} poses for {times.size} times",
        )
    for k, pose in enumerate(poses):
        try:
            check_pose(pose, label, k)
        except InvalidPoseError as exc:
            raise _fail("smoothed poses are finite rigid poses", label, str(exc)) from None
    return poses


def _check_smooth(
    label: str, make: Callable[[], Estimator], data: TrackerData, first: list[Pose]
) -> None:
    """The optional ``smooth``: valid poses, repeatable, from a fresh instance, no state change."""
    fresh = make()
    if not callable(getattr(fresh, "smooth", None)):
        return
    once = _smoothed(label, fresh, data)
    again = _smoothed(label, make(), data)
    deg, mm, k = _max_difference(once, again)
    if deg > 0 or mm > 0:
        raise _fail(
            "the same input gives the same output",
            label,
            f"two smooth calls differ at sample {k} by {deg:.3g} deg and {mm:.3g} mm",
        )
    during = _run(label, make, data, smooth_at=len(data.samples) // 2)
    deg, mm, k = _max_difference(first, during)
    if deg > 0 or mm > 0:
        raise _fail(
            "smooth does not change state",
            label,
            f"a smooth call in the middle of the run moved the prediction at sample {k} by "
            f"{deg:.3g} deg and {mm:.3g} mm",
        )


def _check_read_only(label: str, exc: ValueError, where: str) -> Exception:
    if "read-only" in str(exc):
        return _fail(
            "inputs are read-only",
            label,
            f"{where} wrote into a tracker sample or set-up array ({exc}); copy it first",
        )
    return exc


def _same(a: Pose, b: Pose) -> bool:
    return np.array_equal(a.rotation, b.rotation) and np.array_equal(
        a.translation_mm, b.translation_mm
    )


def _max_difference(a: Sequence[Pose], b: Sequence[Pose]) -> tuple[float, float, int]:
    """Largest rotation (deg) and translation (mm) difference and where it is."""
    worst = (0.0, 0.0, -1)
    for k, (p, q) in enumerate(zip(a, b, strict=True)):
        deg = rotation_angle_deg(p.rotation, q.rotation)
        mm = float(np.linalg.norm(p.translation_mm - q.translation_mm))
        if max(deg, mm) > max(worst[0], worst[1]):
            worst = (deg, mm, k)
    return worst


def check_estimator(
    estimator: str | type | Estimator,
    *,
    params: Mapping[str, Any] | None = None,
    seed: int = 0,
    atol_deg: float = 1e-4,
    atol_mm: float = 1e-4,
) -> None:
    """Check an estimator against the plug-in contract; AssertionError names a broken rule.

    Parameters
    ----------
    estimator : str, class or instance
        A registered name or ``module:Class`` (built with ``params``), a class
        (called with ``params`` as keywords, and ``truth=`` if it sets
        ``needs_truth``), or an instance (reset before each run).
    params : mapping, optional
        Parameters for a name or a class.
    seed : int
        Seed of the generated data.
    atol_deg, atol_mm : float
        How far predictions may move when extra ``predict`` calls at other
        times are made in between (a solver's warm-start cache may leave
        differences at its tolerance); repeated runs must agree exactly.

    Raises
    ------
    AssertionError
        ``"LABEL: RULE: what happened"``, for the first rule broken:

        - *has the contract*: a string ``name`` and callable ``reset``,
          ``update``, ``predict``;
        - *poses are finite rigid poses*: every prediction (before any
          sample, through missing entries and empty samples, at longer
          horizons) is a :class:`~mrisim.geometry.pose.Pose` with a finite
          translation and a rotation in SO(3);
        - *inputs are read-only*: it does not write into samples or the set-up;
        - *predict does not change state*: asking twice gives the same pose,
          and extra questions do not change later answers;
        - *the same input gives the same output*: a second run after
          ``reset`` repeats the first exactly;
        - for an estimator with the optional ``smooth``
          (:mod:`mrisim.estimators.contract`): *smooth gives one pose per
          time*, *smoothed poses are finite rigid poses* (called on a fresh
          instance, before any ``reset``), two calls agree exactly, and
          *smooth does not change state*: a call in the middle of a run
          leaves every later prediction exactly as it was.
    """
    data = generated_tracker_data(seed=seed)
    label, make = _factory(estimator, params, data.motion)
    est = make()
    if not isinstance(getattr(est, "name", None), str):
        raise _fail("has the contract", label, "no string attribute 'name'")
    missing = [m for m in CONTRACT_METHODS if not callable(getattr(est, m, None))]
    if missing:
        raise _fail("has the contract", label, f"no {', '.join(missing)} method")
    est.reset(data.setup)
    try:
        check_pose(est.predict(0.0), label, 0)
    except InvalidPoseError as exc:
        raise _fail("poses are finite rigid poses", label, f"before any sample: {exc}") from None

    first = _run(label, make, data, repeat_predict=True)
    second = _run(label, make, data)
    deg, mm, k = _max_difference(first, second)
    if deg > 0 or mm > 0:
        raise _fail(
            "the same input gives the same output",
            label,
            f"a second run after reset differs at sample {k} by {deg:.3g} deg and {mm:.3g} mm",
        )
    period = data.period_s
    asked = _run(label, make, data, extra_predicts=(2 * period, 5 * period, -period))
    deg, mm, k = _max_difference(first, asked)
    if deg > atol_deg or mm > atol_mm:
        raise _fail(
            "predict does not change state",
            label,
            f"asking for other times in between moved the prediction at sample {k} by "
            f"{deg:.3g} deg and {mm:.3g} mm (allowed {atol_deg:g} deg, {atol_mm:g} mm)",
        )
    _check_smooth(label, make, data, first)
