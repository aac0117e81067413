"""Ground-truth 6-DOF head motion components: the entries of a scenario's ``motion:`` list.

A scenario's ``motion:`` key is a list of components, each a mapping with a
``type`` (``still``, ``step``, ``nod``, ``shake``, ``drift``, ``sinusoid``,
``smooth_random``, ``replay``). Each component gives six parameters as
functions of time, ``[tx, ty, tz]`` in mm and ``[rx, ry, rz]`` in degrees;
:func:`mrisim.motion.model.build_motion` turns the list into a
:class:`~mrisim.motion.model.Motion`, which sums them (the composition rule is
in :mod:`mrisim.motion.model`). A ``replay`` is a recorded sequence of rigid
transforms, replayed exactly.

The pose is relative to the reference pose at t = 0 (``docs/conventions.md``), so
components should be zero at t = 0. All of them are by default; a ``step`` or
episode with ``onset_s: 0``, a ``sinusoid`` with a nonzero ``phase_deg`` or a
``replay`` of a trace that does not start at zero (unless ``zero_at_start``)
start away from the reference pose.

Only the in-plane part reaches the 2D image: the rotation about z
(``theta = atan2(R[1, 0], R[0, 0])``) and ``tx, ty``. For an axial slice of a
supine head, x is left-right, y anterior-posterior and z head-foot: a nod
(about x), a tilt towards a shoulder (about y) and ``tz`` are through-plane,
which the trackers see and estimators estimate but the 2D image model ignores;
a shake ("no", about z) is in-plane.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.spatial.transform import Rotation

from mrisim.config import Bool, FiniteFloat, NonNegativeFloat, PositiveFloat
from mrisim.errors import MrisimInputError
from mrisim.motion.formats import FORMATS, CsvColumns, FormatName, Recording, load_recording
from mrisim.motion.formats.recording import AXIS_PATTERN
from mrisim.motion.formats.trajectory import RecordedTrajectory

__all__ = [
    "StillMotion",
    "StepMotion",
    "NodMotion",
    "ShakeMotion",
    "DriftMotion",
    "SinusoidMotion",
    "SmoothRandomMotion",
    "ReplayMotion",
    "MotionComponent",
    "Params",
    "as_times",
]

Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
NonNegative = NonNegativeFloat
Positive = PositiveFloat
NonNegVec3 = tuple[NonNegative, NonNegative, NonNegative]
Axis = Literal["x", "y", "z"] | Vec3
DeviceAxis = Annotated[str, Field(pattern=AXIS_PATTERN)]

_ZERO3: Vec3 = (0.0, 0.0, 0.0)
_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
_MAX_GRID_POINTS = 4_000_000

#: Six motion parameters at n times, shape (n, 6): tx, ty, tz (mm), rx, ry, rz (deg).
Params = NDArray[np.float64]


# --------------------------------------------------------------------------- shapes


def _raised_cosine(t_s: NDArray[np.float64], onset_s: float, duration_s: float, hold_s: float):
    """Raised-cosine episode: 0 -> 1 over duration/2, hold, 1 -> 0 over duration/2.

    Without a hold this is ``0.5 (1 - cos(2 pi (t - onset) / duration))`` on
    ``[onset, onset + duration]`` and zero outside.
    """
    u = t_s - onset_s
    half = 0.5 * duration_s
    u_eff = np.where(u <= half, u, np.where(u <= half + hold_s, half, u - hold_s))
    inside = (u_eff >= 0.0) & (u_eff <= duration_s)
    return np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * u_eff / duration_s)), 0.0)


def _half_cosine_ramp(u: NDArray[np.float64], ramp_s: float) -> NDArray[np.float64]:
    """Smooth 0 -> 1 ramp over ``[0, ramp_s]`` (a step at 0 if ``ramp_s`` is 0)."""
    if ramp_s <= 0.0:
        return (u >= 0.0).astype(np.float64)
    x = np.clip(u / ramp_s, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def as_times(t_s: ArrayLike) -> NDArray[np.float64]:
    """Times as a float array of shape (n,): a scalar is one time."""
    return np.atleast_1d(np.asarray(t_s, dtype=np.float64)).reshape(-1)


def _axis_rotation_params(axis: Axis, angle_deg: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euler parameters ``(n, 3)`` of rotations by ``angle_deg`` about ``axis``.

    A named axis maps straight onto its Euler parameter (exact, any angle). A
    vector axis is converted exactly with ``Rotation.as_euler("xyz")``.
    """
    out = np.zeros((angle_deg.size, 3))
    if isinstance(axis, str):
        out[:, _AXIS_INDEX[axis]] = angle_deg
        return out
    unit = np.asarray(axis, dtype=np.float64)
    unit = unit / np.linalg.norm(unit)
    rotvec = np.radians(angle_deg)[:, None] * unit[None, :]
    return Rotation.from_rotvec(rotvec).as_euler("xyz", degrees=True)


# --------------------------------------------------------------------------- components


class _Component(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    def _evaluator(self, *, duration_s: float, rng: np.random.Generator, base_dir, where):
        """Return a callable ``t_s (n,) -> params (n, 6)``."""
        return self.parameters

    def parameters(self, t_s: NDArray[np.float64]) -> Params:
        """Parameters ``(n, 6)``; random and replayed components need :func:`build_motion`."""
        raise TypeError(f"a {self.type} component must be built with build_motion first")


class StillMotion(_Component):
    """No motion: an explicit placeholder."""

    type: Literal["still"] = "still"

    def parameters(self, t_s: NDArray[np.float64]) -> Params:
        """All six parameters are zero."""
        return np.zeros((t_s.size, 6))


class StepMotion(_Component):
    """A jump to a new pose at ``onset_s``, optionally smoothed over ``ramp_s``.

    Before the onset all parameters are zero; from ``onset_s + ramp_s`` on they
    equal ``rot_deg`` and ``translation_mm``; in between they follow a half
    cosine ``0.5 (1 - cos(pi (t - onset) / ramp))``. With ``ramp_s = 0`` the
    new pose holds from ``t = onset_s`` (inclusive). ``rot_deg`` x and y and
    ``translation_mm`` z are through-plane: the 2D image does not see them.
    """

    type: Literal["step"] = "step"
    onset_s: NonNegative = Field(description="Time of the jump (s).")
    rot_deg: Vec3 = Field(
        default=_ZERO3, description="Euler angles [rx, ry, rz] after the jump (degrees)."
    )
    translation_mm: Vec3 = Field(
        default=_ZERO3, description="Translation [tx, ty, tz] after the jump (mm)."
    )
    ramp_s: NonNegative = Field(
        default=0.0, description="Duration of a smooth half-cosine transition (s); 0: a jump."
    )

    def parameters(self, t_s: NDArray[np.float64]) -> Params:
        """Parameters ``(n, 6)`` at times ``t_s``."""
        s = _half_cosine_ramp(t_s - self.onset_s, self.ramp_s)
        target = np.array([*self.translation_mm, *self.rot_deg])
        return s[:, None] * target[None, :]


class _Episode(_Component):
    """A raised-cosine rotation (and translation) episode about an axis."""

    type: str  # each subclass narrows it to its Literal; declared here to come first
    axis: Axis = Field(description="Rotation axis: 'x', 'y', 'z' or a 3-vector (normalised).")
    onset_s: NonNegative = Field(description="Start of the episode (s).")
    duration_s: Positive = Field(
        description="Rise plus fall time of the raised cosine (s), not counting hold_s."
    )
    amplitude_deg: FiniteFloat = Field(
        description="Peak rotation about `axis` (degrees); the sign sets the direction."
    )
    translation_mm: Vec3 = Field(
        default=_ZERO3,
        description="Peak translation [tx, ty, tz] (mm), following the same raised cosine.",
    )
    hold_s: NonNegative = Field(default=0.0, description="Time held at the peak (s).")

    @model_validator(mode="after")
    def _axis_nonzero(self):
        axis = self.axis
        if not isinstance(axis, str) and not np.linalg.norm(np.asarray(axis)) > 0:
            raise ValueError("axis must be 'x', 'y', 'z' or a nonzero 3-vector")
        return self

    def parameters(self, t_s: NDArray[np.float64]) -> Params:
        """Parameters ``(n, 6)`` at times ``t_s``.

        The shape is ``0.5 (1 - cos(2 pi u / duration_s))`` with ``u = t -
        onset_s``, rising over the first half of ``duration_s``, held at 1 for
        ``hold_s``, falling over the second half, zero outside.
        """
        s = _raised_cosine(t_s, self.onset_s, self.duration_s, self.hold_s)
        out = np.empty((t_s.size, 6))
        out[:, :3] = s[:, None] * np.asarray(self.translation_mm)[None, :]
        out[:, 3:] = _axis_rotation_params(self.axis, self.amplitude_deg * s)
        return out


class NodMotion(_Episode):
    """A nod: raised-cosine rotation about ``axis``, by default x (left-right axis).

    For an axial slice, x is through-plane: the trackers see a nod but the 2D
    image only sees its in-plane parts (a rotation about z and ``tx, ty``); add
    ``translation_mm`` to model the head's centre moving with the nod. A vector
    ``axis`` is normalised; its rotation is converted to Euler parameters
    exactly. The episode lasts ``duration_s + hold_s`` from ``onset_s``.
    """

    type: Literal["nod"] = "nod"
    axis: Axis = Field(
        default="x",
        description="Rotation axis: 'x', 'y', 'z' or a 3-vector (normalised). Default 'x'.",
    )


class ShakeMotion(_Episode):
    """A head shake ("no"): raised-cosine rotation about ``axis``, by default z.

    z is the head-foot axis, so for an axial slice a shake is in-plane and the
    2D image sees it whole. Otherwise identical to :class:`NodMotion`.
    """

    type: Literal["shake"] = "shake"
    axis: Axis = Field(
        default="z",
        description="Rotation axis: 'x', 'y', 'z' or a 3-vector (normalised). Default 'z'.",
    )


class DriftMotion(_Component):
    """Linear drift from ``onset_s`` until ``until_s`` (then held), zero before."""

    type: Literal["drift"] = "drift"
    rate_deg_per_s: Vec3 = Field(
        default=_ZERO3, description="Rates of [rx, ry, rz] (degrees per second)."
    )
    rate_mm_per_s: Vec3 = Field(
        default=_ZERO3, description="Rates of [tx, ty, tz] (mm per second)."
    )
    onset_s: NonNegative = Field(default=0.0, description="Start of the drift (s).")
    until_s: Positive | None = Field(
        default=None, description="End of the drift (s); the pose is held after it. None: never."
    )

    @model_validator(mode="after")
    def _until_after_onset(self):
        if self.until_s is not None and self.until_s <= self.onset_s:
            raise ValueError("until_s must be greater than onset_s")
        return self

    def parameters(self, t_s: NDArray[np.float64]) -> Params:
        """Parameters ``(n, 6)``: ``rate * (clip(t, onset, until) - onset)``."""
        upper = np.inf if self.until_s is None else self.until_s
        elapsed = np.clip(t_s, self.onset_s, upper) - self.onset_s
        rate = np.array([*self.rate_mm_per_s, *self.rate_deg_per_s])
        return elapsed[:, None] * rate[None, :]


class SinusoidMotion(_Component):
    """Periodic motion such as breathing: ``A sin(2 pi f t + phase)``.

    With the default ``phase_deg: 0`` it starts at the reference pose.
    """

    type: Literal["sinusoid"] = "sinusoid"
    amplitude_deg: Vec3 = Field(default=_ZERO3, description="Amplitudes of [rx, ry, rz] (degrees).")
    amplitude_mm: Vec3 = Field(default=_ZERO3, description="Amplitudes of [tx, ty, tz] (mm).")
    frequency_hz: Positive = Field(description="Frequency (Hz), e.g. 0.25 for breathing.")
    phase_deg: FiniteFloat = Field(default=0.0, description="Phase at t = 0 (degrees).")

    def parameters(self, t_s: NDArray[np.float64]) -> Params:
        """Parameters ``(n, 6)`` at times ``t_s``."""
        s = np.sin(2.0 * np.pi * self.frequency_hz * t_s + np.radians(self.phase_deg))
        amp = np.array([*self.amplitude_mm, *self.amplitude_deg])
        return s[:, None] * amp[None, :]


class SmoothRandomMotion(_Component):
    """Band-limited random motion with still periods, drawn from the run's Generator.

    White noise on a fine grid (16 samples per 1/bandwidth_hz) is low-pass
    filtered with a zero-phase 4th-order Butterworth filter (``sosfiltfilt``,
    cutoff ``bandwidth_hz``), shifted to start at zero (the reference pose at
    t = 0) and scaled so that each axis has the requested RMS over the moving
    time. During ``still_periods_s`` the motion is frozen: the signal is played
    on a warped clock that slows smoothly to a stop over ``transition_s``
    before each still period, stands still in it and speeds up again over
    ``transition_s`` after it, so the pose is held flat and its velocity stays
    continuous. Slowing the clock only lowers frequencies. Outside
    ``[0, duration_s]`` the end values are held. The same seed gives the same
    motion (the draws follow the component order in the list).
    """

    type: Literal["smooth_random"] = "smooth_random"
    rms_deg: NonNegative | NonNegVec3 = Field(
        default=0.0, description="RMS of [rx, ry, rz] (degrees): one number for all or three."
    )
    rms_mm: NonNegative | NonNegVec3 = Field(
        default=0.0, description="RMS of [tx, ty, tz] (mm): one number for all or three."
    )
    bandwidth_hz: Positive = Field(description="Low-pass cutoff of the random motion (Hz).")
    still_periods_s: list[tuple[FiniteFloat, FiniteFloat]] = Field(
        default_factory=list, description="[[start, end], ...] (s) during which the pose is held."
    )
    transition_s: NonNegative | None = Field(
        default=None,
        description="Smooth slow-down/speed-up time around still periods (s); "
        "None: 0.5 / bandwidth_hz.",
    )

    @model_validator(mode="after")
    def _periods_ordered(self):
        for i, (start, end) in enumerate(self.still_periods_s):
            if not end > start:
                raise ValueError(f"still_periods_s[{i}]: end must be greater than start")
        return self

    def _evaluator(self, *, duration_s: float, rng: np.random.Generator, base_dir, where):
        t_grid, values = self.sample_grid(duration_s=duration_s, rng=rng, where=where)
        from scipy.interpolate import PchipInterpolator  # imported when used: slow to import

        interp = PchipInterpolator(t_grid, values, axis=0, extrapolate=False)

        def evaluate(t_s: NDArray[np.float64]) -> Params:
            return interp(np.clip(t_s, t_grid[0], t_grid[-1]))

        return evaluate

    def clock_rate(self, t_s: NDArray[np.float64], *, transition_s: float) -> NDArray[np.float64]:
        """Rate of the warped clock: 1 while moving, 0 in still periods, smooth between."""
        w = np.ones_like(t_s)
        for start, end in self.still_periods_s:
            down = 1.0 - _half_cosine_ramp(t_s - (start - transition_s), transition_s)
            up = _half_cosine_ramp(t_s - end, transition_s)
            inside = (t_s >= start) & (t_s <= end)
            w = w * np.where(t_s < start, down, np.where(inside, 0.0, up))
        return w

    def sample_grid(
        self, *, duration_s: float, rng: np.random.Generator, where: str = "motion"
    ) -> tuple[NDArray[np.float64], Params]:
        """The motion on its internal grid over ``[0, duration_s]``: ``(t (m,), params (m, 6))``."""
        bandwidth = self.bandwidth_hz
        n = max(64, math.ceil(duration_s * 16.0 * bandwidth))
        if n > _MAX_GRID_POINTS:
            raise MrisimInputError(
                f"{where}: smooth_random needs {n} grid points for bandwidth_hz={bandwidth} over "
                f"{duration_s} s; allowed: bandwidth_hz * duration_s <= {_MAX_GRID_POINTS // 16}"
            )
        dt = duration_s / n
        t_grid = np.arange(n + 1) * dt
        transition = 0.5 / bandwidth if self.transition_s is None else self.transition_s
        w = self.clock_rate(t_grid, transition_s=transition)
        tau = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * dt)])

        # Noise on the warped clock's own uniform grid, padded against filter edge effects.
        n_tau = math.ceil(tau[-1] / dt) + 1
        pad = math.ceil(8.0 / (bandwidth * dt))
        noise = rng.standard_normal((n_tau + 2 * pad, 6))
        from scipy.signal import butter, sosfiltfilt  # imported when used: slow to import

        sos = butter(4, bandwidth, btype="low", fs=1.0 / dt, output="sos")
        x = sosfiltfilt(sos, noise, axis=0)[pad : pad + n_tau]
        x = x - x[0]
        rms_now = np.sqrt(np.mean(x**2, axis=0))
        target = np.concatenate(
            [np.broadcast_to(self.rms_mm, (3,)), np.broadcast_to(self.rms_deg, (3,))]
        )
        scale = np.divide(target, rms_now, out=np.zeros(6), where=rms_now > 0)
        x = x * scale[None, :]

        tau_grid = np.arange(n_tau) * dt
        values = np.stack([np.interp(tau, tau_grid, x[:, j]) for j in range(6)], axis=1)
        return t_grid, values


class ReplayMotion(_Component):
    """Replay of a recorded head trajectory: a file of rigid transforms, in any known format.

    ``format`` names the file's format (``fsl_par``, ``spm_rp``, ``afni_1d``,
    ``fmriprep_tsv``, ``mne_pos``, ``xpace_log``, ``csv``; guessed from the
    file where unambiguous, see :func:`mrisim.motion.formats.guess_format`).
    Each format's units, rotation convention and transform direction are
    converted to head-to-device rigid transforms on mrisim's axes
    (``device_axes`` overrides the format's axis map); ``docs/motion-formats.md``
    has the table. Formats without time stamps take ``sample_period_s`` (the
    TR); ``csv`` takes a ``columns`` map (mrisim's own trace columns by
    default). The replay is exact as rigid motion (rotations composed, see
    :class:`~mrisim.motion.formats.trajectory.RecordedTrajectory`): scenario
    time ``t`` plays recording time ``t_first + time_offset_s + t``;
    ``zero_at_start`` makes the pose played at t = 0 the reference pose
    (``R_rel = R(t) R(t0)^T``, ``d_rel = d(t) - R_rel d(t0)``; default: on for
    recordings, off for ``csv``, whose poses are already relative to the
    reference). Outside the recording the end poses are held. ``file`` is
    relative to the scenario file's directory.

    Combined with other components, the summed parametric motion is applied
    first and the replayed transform on top of it (:meth:`Motion.rotations_translations`).
    """

    type: Literal["replay"] = "replay"
    file: str = Field(
        min_length=1, description="Motion file path, relative to the scenario file's directory."
    )
    format: FormatName | None = Field(
        default=None, description="File format; None: guessed from the file's name and first line."
    )
    sample_period_s: Positive | None = Field(
        default=None, description="Time between samples (the TR) for formats without time stamps."
    )
    columns: CsvColumns | None = Field(
        default=None, description="Column map of a csv file (default: mrisim's trace columns)."
    )
    device_axes: tuple[DeviceAxis, DeviceAxis, DeviceAxis] | None = Field(
        default=None,
        description="Device axis behind mrisim's x, y, z, e.g. ['-x', '-y', 'z']; "
        "None: the format's default.",
    )
    time_offset_s: FiniteFloat = Field(
        default=0.0, description="Recording time after its first sample played at t = 0 (s)."
    )
    scale: FiniteFloat = Field(
        default=1.0, description="Factor on the rotation angle and the translation."
    )
    interpolation: Literal["linear", "pchip"] = Field(
        default="linear", description="Between samples: geodesic/linear, or PCHIP."
    )
    zero_at_start: Bool | None = Field(
        default=None,
        description="Take poses relative to the pose played at t = 0 (composed, not subtracted); "
        "None: on for recordings, off for csv.",
    )

    def resolve_path(self, base_dir: Path | None) -> Path:
        """The trace file's path: ``file`` relative to ``base_dir`` (cwd if None)."""
        path = Path(self.file).expanduser()
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        return path

    def load(self, base_dir: Path | None, *, where: str = "replay") -> Recording:
        """The recording on mrisim's axes (one-line MrisimInputError for a bad file)."""
        return load_recording(
            self.resolve_path(base_dir),
            format=self.format,
            sample_period_s=self.sample_period_s,
            columns=self.columns,
            device_axes=self.device_axes,
            where=where,
        )

    def trajectory(self, base_dir: Path | None, *, where: str = "replay") -> RecordedTrajectory:
        """The replayed rigid trajectory in scenario time."""
        rec = self.load(base_dir, where=where)
        zero = (
            FORMATS[rec.format].zero_at_start if self.zero_at_start is None else self.zero_at_start
        )
        return RecordedTrajectory(
            rec,
            interpolation=self.interpolation,
            time_offset_s=self.time_offset_s,
            zero_at_start=zero,
            scale=self.scale,
        )

    def _evaluator(self, *, duration_s: float, rng: np.random.Generator, base_dir, where):
        return self.trajectory(base_dir, where=f"{where}.file")


MotionComponent = Annotated[
    StillMotion
    | StepMotion
    | NodMotion
    | ShakeMotion
    | DriftMotion
    | SinusoidMotion
    | SmoothRandomMotion
    | ReplayMotion,
    Field(discriminator="type"),
]
