"""Standard data out: ISMRMRD raw data (:mod:`.ismrmrd`) and NIfTI images (:mod:`.nifti`).

Both are written by :func:`mrisim.run.folder.write_run` when a run asks for them
(``mrisim run --ismrmrd --nifti`` or the scenario's ``output:`` keys); the
layouts and conventions are in ``docs/results.md`` and ``docs/motion-formats.md``.
"""
