# The 3D analytical Shepp-Logan head of Koay, Sarlls and Ozarslan, for mrisim.
#
# Format: see parse_ellipsoid_phantom in mrisim/phantom/ellipsoids.py. Ten
# ellipsoids whose intensities ADD where they overlap; closed-form 3D k-space,
# slab signals by a 1D quadrature along the slice normal (exponentially
# convergent).
#
# Source: C. G. Koay, J. E. Sarlls and E. Ozarslan, "Three-dimensional
# analytical magnetic resonance imaging phantom in the Fourier domain", Magn.
# Reson. Med. 58:430-436 (2007), doi:10.1002/mrm.21292, Table 1: centres
# (x0, y0, z0), semi-axes (a, b, c), the rotation theta about z and the
# intensity rho, in units of the unit cube [-1, 1]^3. The table is read here
# as tabulated by BART (mrirecon/bart, src/simu/shepplogan.c, array
# shepplogan3d), with theta = 3 pi / 5 = 108 deg, 2 pi / 5 = 72 deg and
# pi / 2 = 90 deg. theta turns the a axis from x towards y (counter-clockwise
# seen from +z: rotation_deg [0, 0, theta]); with it ellipsoids c and d are the
# 2D Shepp-Logan ventricles (-18 and +18 deg tilts of their long axes from y).
#
# Scale: 1 unit = 100 mm, so the skull is 138 x 184 x 180 mm (x, y, z); x
# right, y up (anterior) in the displayed axial image, z head-foot towards the
# vertex. The ventricles, the three small "tumours" and the posterior pair lie
# at z = -25 mm (slice1); ellipsoids i and j at z = +62.5 mm (slice_top).
name: shepp_logan3d
dimensions: 3
kind: ellipsoids
description: >-
  3D analytical Shepp-Logan head (Koay, Sarlls and Ozarslan, MRM 2007, Table 1),
  scaled to 100 mm per unit.
scale_mm: 100.0
slices:
  slice1: -25.0
  slice_centre: 0.0
  slice_top: 62.5
ellipsoids:
  - {label: a_skull, centre: [0.0, 0.0, 0.0], semi_axes: [0.69, 0.92, 0.9], intensity: 2.0}
  - {label: b_brain, centre: [0.0, 0.0, 0.0], semi_axes: [0.6624, 0.874, 0.88], intensity: -0.8}
  - {label: c_ventricle, centre: [-0.22, 0.0, -0.25], semi_axes: [0.41, 0.16, 0.21],
     rotation_deg: [0.0, 0.0, 108.0], intensity: -0.2}
  - {label: d_ventricle, centre: [0.22, 0.0, -0.25], semi_axes: [0.31, 0.11, 0.22],
     rotation_deg: [0.0, 0.0, 72.0], intensity: -0.2}
  - {label: e, centre: [0.0, 0.35, -0.25], semi_axes: [0.21, 0.25, 0.5], intensity: 0.2}
  - {label: f, centre: [0.0, 0.1, -0.25], semi_axes: [0.046, 0.046, 0.046], intensity: 0.2}
  - {label: g, centre: [-0.08, -0.65, -0.25], semi_axes: [0.046, 0.023, 0.02], intensity: 0.1}
  - {label: h, centre: [0.06, -0.65, -0.25], semi_axes: [0.046, 0.023, 0.02],
     rotation_deg: [0.0, 0.0, 90.0], intensity: 0.1}
  - {label: i, centre: [0.06, -0.105, 0.625], semi_axes: [0.056, 0.04, 0.1],
     rotation_deg: [0.0, 0.0, 90.0], intensity: 0.2}
  - {label: j, centre: [0.0, 0.1, 0.625], semi_axes: [0.056, 0.056, 0.1], intensity: -0.2}
