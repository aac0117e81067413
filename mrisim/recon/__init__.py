"""Reconstruction: from recorded spokes to an image.

- :mod:`~mrisim.recon.nufft`: the NUFFT operator and reconstruction (finufft,
  plans reused);
- :mod:`~mrisim.recon.iterative`: iterative least squares (the Toeplitz normal
  operator, CG, CG-SENSE);
- :mod:`~mrisim.recon.density`: density weights by name, Voronoi cells;
- :mod:`~mrisim.recon.coil_combination`: SENSE and root-sum-of-squares, the
  ``CoilCombiner``;
- :mod:`~mrisim.recon.spoke_correction`: retrospective correction of spokes
  (moved coordinates, phase and density weights).
"""
