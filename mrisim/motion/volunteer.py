"""A long volunteer-like motion trace: random episodes separated by still time."""

from __future__ import annotations

import numpy as np

from mrisim.motion.components import MotionComponent, NodMotion, ShakeMotion, StepMotion

__all__ = ["volunteer_trace"]


def volunteer_trace(
    duration_s: float,
    *,
    rng: np.random.Generator,
    first_onset_s: float = 5.0,
    mean_gap_s: float = 20.0,
    min_gap_s: float = 5.0,
    amplitude_deg: float = 2.0,
    translation_mm: float = 2.0,
) -> list[MotionComponent]:
    """Components of a long volunteer-like trace: episodes separated by still time.

    Episodes start at ``first_onset_s`` and then after gaps of ``min_gap_s`` plus
    an exponential time of mean ``mean_gap_s``. Each is, at random, a nod
    (about x, with the head's centre moving in y and z), a tilt (about y), an
    in-plane shake (about z, with a small in-plane shift) lasting 1-4 s and
    sometimes held up to 2 s, or a resettle (a ``step`` with a 0.5-2 s ramp to
    a new resting pose, which stays). Peak angles are up to ``amplitude_deg``
    and peak translations up to ``translation_mm``.

    Parameters
    ----------
    duration_s : float
        Length of the trace (s); no episode starts after it.
    rng : numpy.random.Generator
        Source of the episodes.

    Returns
    -------
    list of MotionComponent
        Pass to :func:`build_motion`, or dump with ``model_dump()`` for YAML.
    """
    comps: list[MotionComponent] = []
    t = first_onset_s
    while t < duration_s:
        kind = rng.choice(["nod", "tilt", "shake", "resettle"], p=[0.35, 0.25, 0.2, 0.2])
        amp = float(rng.uniform(0.3, 1.0) * amplitude_deg * rng.choice([-1.0, 1.0]))
        shift = rng.uniform(-1.0, 1.0, size=3) * translation_mm
        length = float(rng.uniform(1.0, 4.0))
        hold = float(rng.uniform(0.0, 2.0)) if rng.random() < 0.3 else 0.0
        if kind == "resettle":
            rot = rng.uniform(-0.3, 0.3, size=3) * amplitude_deg
            ramp = float(rng.uniform(0.5, 2.0))
            comps.append(
                StepMotion(
                    onset_s=t,
                    rot_deg=tuple(rot),
                    translation_mm=tuple(0.3 * shift),
                    ramp_s=ramp,
                )
            )
            length, hold = ramp, 0.0
        elif kind == "nod":
            comps.append(
                NodMotion(
                    onset_s=t,
                    duration_s=length,
                    hold_s=hold,
                    amplitude_deg=amp,
                    translation_mm=(0.0, shift[1], shift[2]),
                )
            )
        elif kind == "tilt":
            comps.append(
                NodMotion(
                    axis="y",
                    onset_s=t,
                    duration_s=length,
                    hold_s=hold,
                    amplitude_deg=amp,
                    translation_mm=(0.2 * shift[0], 0.0, 0.0),
                )
            )
        else:
            comps.append(
                ShakeMotion(
                    axis="z",
                    onset_s=t,
                    duration_s=length,
                    hold_s=hold,
                    amplitude_deg=0.5 * amp,
                    translation_mm=(0.5 * shift[0], 0.5 * shift[1], 0.0),
                )
            )
        t += length + hold + min_gap_s + float(rng.exponential(mean_gap_s))
    return comps
