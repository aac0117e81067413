"""Readers of recorded head motion: fMRI realignment files, MEG head positions, tracker logs.

One module per format (``fsl_par``, ``spm_rp``, ``afni_1d``, ``fmriprep_tsv``,
``mne_pos``, ``xpace_log``, ``csv_table``), each turning its file into a
:class:`~mrisim.motion.formats.recording.Recording` of head-to-device
transforms; :mod:`~mrisim.motion.formats.registry` names them, guesses a
file's format and maps the device axes to mrisim's. The conventions of every
format are in ``docs/motion-formats.md``.
"""

from mrisim.motion.formats.csv_table import CsvColumns
from mrisim.motion.formats.recording import Recording, relative_to
from mrisim.motion.formats.registry import FORMATS, FormatName, guess_format, load_recording

__all__ = [
    "CsvColumns",
    "FORMATS",
    "FormatName",
    "Recording",
    "guess_format",
    "load_recording",
    "relative_to",
]
