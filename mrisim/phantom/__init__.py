"""Phantoms: analytic objects with closed-form k-space, and their files.

- :mod:`~mrisim.phantom.shapes2d`, :mod:`~mrisim.phantom.phantom2d`: 2D shapes and
  phantoms (the planar model);
- :mod:`~mrisim.phantom.shapes3d`, :mod:`~mrisim.phantom.phantom3d`: prisms with
  exact 3D transforms and slab signals, 3D phantoms;
- :mod:`~mrisim.phantom.slice_profile`: slice profiles;
- :mod:`~mrisim.phantom.files`: ``phantoms/*.yaml``, :func:`~mrisim.phantom.files.load_phantom`;
- :mod:`~mrisim.phantom.acr_measure`: the ACR slice-thickness and slice-position
  measurements.
"""
