"""Where the exports go in a run folder, what they cannot hold, and how a failed one is reported.

The file names mirror ``results.h5`` (``gold/``, ``estimators/LABEL/``)::

    ismrmrd/gold.h5                           the gold standard
    ismrmrd/estimators/LABEL.h5               one per estimator
    nifti/gold/magnitude.nii.gz               the gold standard (float32)
    nifti/gold/complex.nii.gz                 ... and its complex image (complex64)
    nifti/estimators/LABEL/magnitude.nii.gz   one folder per estimator
    nifti/estimators/LABEL/complex.nii.gz

No two of them can be the same file: the gold standard's lie outside
``estimators/`` under fixed names, each estimator's are named by its label
alone (a label is unique in its run and holds no ``/``; it never starts with
``.``), and magnitude and complex images have fixed, different names. Labels
that differ only in case would still meet on a case-insensitive file system
(macOS, Windows): :func:`export_problem` refuses them when an export is asked
for, with what else an export cannot hold, so that ``mrisim validate`` (and
``run``, before any simulation) says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

__all__ = [
    "ExportFailed",
    "MAX_MRD_SPOKES",
    "export_problem",
    "ismrmrd_file",
    "nifti_folder",
]

#: The MRD's spoke counter ``idx.kspace_encode_step_1`` (and its XML limits) is 16-bit unsigned.
MAX_MRD_SPOKES = 2**16


class ExportFailed(Exception):  # noqa: N818 - named for what the user reads
    """One or more exports failed after the run's own results were written.

    The message is one line per failed export, naming it; the run folder
    holds ``results.h5``, ``metrics.json`` and the figures, complete, and no
    part of the failed export.
    """


def ismrmrd_file(root: Path, label: str | None) -> Path:
    """The ISMRMRD file of an estimator (``label``) or of the gold standard (None)."""
    base = Path(root) / "ismrmrd"
    return base / "gold.h5" if label is None else base / "estimators" / f"{label}.h5"


def nifti_folder(root: Path, label: str | None) -> Path:
    """The folder of an estimator's (``label``) or the gold standard's (None) NIfTI images."""
    base = Path(root) / "nifti"
    return base / "gold" if label is None else base / "estimators" / label


def export_problem(
    *,
    labels: Sequence[str],
    n_spokes: int,
    ismrmrd: bool,
    nifti: bool,
    where: str,
) -> str | None:
    """What the asked-for exports cannot hold, as one line naming ``where``; None if nothing.

    Parameters
    ----------
    labels : sequence of str
        The estimators' labels, in order.
    n_spokes : int
        Spokes per acquisition.
    ismrmrd, nifti : bool
        The exports asked for.
    where : str
        The scenario file, for the message.
    """
    if not (ismrmrd or nifti):
        return None
    folded: dict[str, str] = {}
    for label in labels:
        other = folded.setdefault(label.casefold(), label)
        if other != label:
            return (
                f"{where}: estimators: the labels {other!r} and {label!r} differ only in case, "
                "and their export files would be one file on a case-insensitive file system "
                "(macOS, Windows); give one another name"
            )
    if ismrmrd and n_spokes > MAX_MRD_SPOKES:
        return (
            f"{where}: acquisition.n_spokes: {n_spokes} spokes do not fit the ISMRMRD export "
            f"(its spoke counter is 16-bit); allowed with --ismrmrd: at most {MAX_MRD_SPOKES}"
        )
    return None
