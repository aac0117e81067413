"""Ground-truth head motion: components, the trajectory, trace files and recordings.

The public API in one import::

    from mrisim.motion import build_motion, volunteer_trace, write_trace_csv

:mod:`~mrisim.motion.components` holds the component models of a scenario's
``motion:`` list, :mod:`~mrisim.motion.model` the trajectory they build
(:class:`Motion`, :func:`build_motion`, :func:`check_reach`),
:mod:`~mrisim.motion.trace_files` mrisim's own trace CSV,
:mod:`~mrisim.motion.volunteer` the volunteer-like trace; the readers of other
tools' motion files are in :mod:`~mrisim.motion.formats`, the still test in
:mod:`~mrisim.motion.stillness` and ``mrisim trace`` in :mod:`~mrisim.motion.summary`.
"""

from mrisim.motion.components import (
    DriftMotion,
    MotionComponent,
    NodMotion,
    ReplayMotion,
    ShakeMotion,
    SinusoidMotion,
    SmoothRandomMotion,
    StepMotion,
    StillMotion,
)
from mrisim.motion.model import MAX_REACH_MM, Motion, build_motion, check_reach
from mrisim.motion.trace_files import TRACE_COLUMNS, read_trace_csv, write_trace_csv
from mrisim.motion.volunteer import volunteer_trace

__all__ = [
    "TRACE_COLUMNS",
    "StillMotion",
    "StepMotion",
    "NodMotion",
    "ShakeMotion",
    "DriftMotion",
    "SinusoidMotion",
    "SmoothRandomMotion",
    "ReplayMotion",
    "MotionComponent",
    "Motion",
    "build_motion",
    "check_reach",
    "MAX_REACH_MM",
    "read_trace_csv",
    "write_trace_csv",
    "volunteer_trace",
]
