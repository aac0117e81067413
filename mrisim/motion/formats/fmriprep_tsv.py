"""fMRIPrep confounds (``*_desc-confounds_timeseries.tsv``, formerly ``_regressors``).

The columns ``trans_x trans_y trans_z`` (mm) and ``rot_x rot_y rot_z`` (rad)
are MCFLIRT's ``.par`` values reordered translations-first (fMRIPrep runs
MCFLIRT for head-motion correction and niworkflows' ``normalize_mc_params``
maps FSL rows with ``params[[3, 4, 5, 0, 1, 2]]``), so every convention is
:mod:`~mrisim.motion.formats.fsl_par`'s. Other columns are ignored; the six
must be numbers (``n/a`` only appears in derivative columns). No time
stamps: give ``sample_period_s``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrisim.motion.formats import fsl_par
from mrisim.motion.formats.realign import check_radians, head_motion
from mrisim.motion.formats.recording import Recording
from mrisim.motion.formats.table import (
    check_samples,
    named_columns,
    regular_times,
)

__all__ = ["COLUMNS", "read"]

COLUMNS = ["trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"]
DEVICE_AXES = fsl_par.DEVICE_AXES


def read(path: Path, *, sample_period_s: float | None = None, where: str = "replay") -> Recording:
    """Read the motion columns of a confounds TSV."""
    data, _ = named_columns(path, COLUMNS, delimiter="\t", where=where)
    check_samples(data.shape[0], path=path, where=where)
    check_radians(data[:, 3:], path=path, where=where, fmt="fmriprep_tsv")
    t = regular_times(data.shape[0], sample_period_s, fmt="fmriprep_tsv", where=where)
    par = np.column_stack([data[:, 3:], data[:, :3]])
    rot, d = head_motion(*fsl_par.correction(par))
    return Recording(Path(path), "fmriprep_tsv", t, rot, d, timed=False)
