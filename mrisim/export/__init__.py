"""Standard data out: ISMRMRD raw data (:mod:`.ismrmrd`) and NIfTI images (:mod:`.nifti`).

:mod:`.frames` is the one map from mrisim's scanner frame to the formats'
patient frames (MRD LPS, NIfTI RAS) and :mod:`.layout` the file names, what
an export cannot hold and how a failed one is reported. The run's side,
:func:`mrisim.run.exports.write_exports`, hands them plain arrays when a run
asks for them (``mrisim run --ismrmrd --nifti`` or the scenario's
``output:`` keys); the layout and conventions are in ``docs/exports.md``.
"""
