# 3D model of the ACR large MRI phantom around slice 1 (and slice 11's wedges), for mrisim.
#
# Format: see the docstring of mrisim/phantom/phantom3d.py. Lengths in mm, angles in
# degrees. Intensities ADD: each prism adds its intensity to what lies under it.
#
# Frame. x right and y up in the displayed axial image (as acr_slice1), z along
# the phantom's axis towards slice 11. The origin is the centre of slice 1: the
# vertex of the crossed slice-position wedges and the crossing of the
# slice-thickness ramps, where the ACR protocol places slice 1. Rotations of
# the motion are about this point, as for the 2D phantom. With this frame,
# slice n of the ACR series is at z = 10 (n - 1) mm (key `slices`).
#
# Sources:
# [G]  ACR, "Phantom Test Guidance for the ACR MRI Accreditation Program"
#      (large phantom): inside length 148 mm, inside diameter 190 mm; the
#      axial series of 11 slices, 5 mm thick with 5 mm gaps (slice centres
#      10 mm apart); slice 1 holds the resolution insert, the slice-thickness
#      insert (two crossed signal ramps of slope 1:10) and a pair of crossed
#      45-degree wedges for slice position, which slice 11 has too; slice
#      thickness = 0.2 top bottom / (top + bottom); the bar-length difference
#      is twice the slice displacement.
# [O]  ACR, "Overview - ACR MRI accreditation phantom" (the phantom's
#      specification sheet): the resolution insert is "three matrices of holes
#      in an 11 mm thick bar", hole diameters 1.1, 1.0 and 0.9 mm, the spaces
#      between holes equal to the diameters; the ramps are "two ramps of test
#      solution which descend at a 1:10 ratio"; interior diameter 190 mm.
# [P]  pylinac, pylinac/acr.py (jrkerns/pylinac): MRSlice1Module ROI geometry
#      (distance mm at angle, 0 deg = right, +90 deg = down in the image;
#      converted to y up as x = r cos a, y = -r sin a): the six resolution
#      arrays; the thickness ROIs, 100 x 3 mm at -3 and +2.5 mm along +90 deg,
#      i.e. the ramp strips at y = +3 and y = -2.5; the position ROIs, 2 x
#      25 mm at 65 mm and -90 +- 2.5 deg, i.e. bars at x = +-2.84 mm around
#      y = 65; MR_SLICE11_MODULE_OFFSET_MM = 100 (slice 11 is 100 mm from
#      slice 1).
# [M]  Model choice, not from a drawing (stated so that nobody mistakes it
#      for a measured dimension).
#
# Numbers:
# - Water: a cylinder of radius 95 mm [G, O] and length 148 mm [G]. The
#   11-slice series is taken as centred in it [M], so the water runs from
#   z = -24 to z = 124 (slice 1 is 24 mm from the inner end face).
# - Acrylic shell: side wall and end plates 6 mm thick [M] (outer radius
#   101 mm, length 160 mm), net intensity 0.05 [M]: solid plastic gives almost
#   no MR signal; a faint level keeps outlines visible (as in acr_slice1).
# - Resolution insert: a plastic block 84 x 22 mm in-plane [M] (the box of
#   acr_slice1) and 11 mm along z [O], centred on slice 1 [M]; six 4 x 4 arrays
#   of water-filled holes running along z through the block, diameters 1.1,
#   1.0, 0.9 mm, centre pitch twice the diameter [O], at pylinac's ROI centres
#   [P] (plain 4 x 4 grids [M], as in acr_slice1).
# - Slice-thickness insert: a plastic block 120 x 14 mm in-plane (as
#   acr_slice1 [M]) and 20 mm along z [M], holding two crossed ramps [G, O]:
#   thin sheets of solution inclined at slope 1:10 (atan 0.1 = 5.7106 deg)
#   about the y axis, one rising with x (strip at y = +3 [P]) and one falling
#   (strip at y = -2.5 [P]), crossing at the centre of slice 1 [G]. Each sheet
#   is 1 mm thick normal to its plane, 2 mm tall in y and 120 mm long along its
#   incline [M]. A slab of thickness T cuts a strip whose profile along x has
#   its half-maximum length 10 T exactly (T >= 1 mm), the ACR ramp property.
# - Slice-position wedges: two plastic bars 4 mm wide in x [M], centred at
#   x = -2.85 and +2.85 mm [P], whose lower ends lie on crossed 45-degree faces
#   [G]: at height z the left bar's lower end is at y = 65 - (z - z_v) mm and
#   the right bar's at 65 + (z - z_v) [P for the 65 mm], z_v the vertex (0 for
#   slice 1, 100 for slice 11 [P]). Each bar is modelled as a 15 mm bar swept
#   at 45 degrees over |z - z_v| <= 12 mm [M] (a sheared box): its upper end
#   moves with z too, where the real bar's stays put. The ACR bar-length
#   difference is the difference of the lower ends, which this model has
#   exactly: a slab displaced by dz along z moves the left bar's lower end
#   down by dz and the right one's up by dz, a left-minus-right difference of
#   2 dz [G]. (A faithful fixed upper end makes the bar a prism along x,
#   whose slab signal under a tilt needs five clipped-polygon transforms per
#   spoke instead of one closed form; its upper end, 15 mm above the lower,
#   enters no measurement.)
name: acr
dimensions: 3
description: >-
  ACR large MRI phantom, 3D, around slice 1: water cylinder in an acrylic
  shell, resolution insert (1.1/1.0/0.9 mm hole arrays in an 11 mm bar), two
  crossed 1:10 slice-thickness ramps, crossed 45-degree slice-position wedges
  (slices 1 and 11).
regions:
  resolution_insert: [-24.0, 41.0, -49.0, -29.0]
  slice_thickness_insert: [-62.0, 62.0, -9.0, 9.0]
  slice_position_bars: [-15.0, 15.0, 52.0, 84.0]
slices: {slice1: 0.0, slice2: 10.0, slice3: 20.0, slice4: 30.0, slice5: 40.0, slice6: 50.0,
         slice7: 60.0, slice8: 70.0, slice9: 80.0, slice10: 90.0, slice11: 100.0}
shapes:
  # phantom body
  - {type: prism, label: acrylic shell, section: {type: disk, radius_mm: 101.0},
     length_mm: 160.0, centre_mm: [0.0, 0.0, 50.0], intensity: 0.05}
  - {type: prism, label: water, section: {type: disk, radius_mm: 95.0},
     length_mm: 148.0, centre_mm: [0.0, 0.0, 50.0], intensity: 0.95}
  # slice-position wedges, slices 1 and 11: bars sheared at 45 degrees (plastic in water)
  - {type: prism, label: slice-1 position wedge left, length_mm: 24.0, shear: [0.0, -1.0],
     section: {type: rectangle, centre_mm: [-2.85, 72.5], size_mm: [4.0, 15.0]}, intensity: -0.95}
  - {type: prism, label: slice-1 position wedge right, length_mm: 24.0, shear: [0.0, 1.0],
     section: {type: rectangle, centre_mm: [2.85, 72.5], size_mm: [4.0, 15.0]}, intensity: -0.95}
  - {type: prism, label: slice-11 position wedge left, length_mm: 24.0, shear: [0.0, -1.0],
     centre_mm: [0.0, 0.0, 100.0], intensity: -0.95,
     section: {type: rectangle, centre_mm: [-2.85, 72.5], size_mm: [4.0, 15.0]}}
  - {type: prism, label: slice-11 position wedge right, length_mm: 24.0, shear: [0.0, 1.0],
     centre_mm: [0.0, 0.0, 100.0], intensity: -0.95,
     section: {type: rectangle, centre_mm: [2.85, 72.5], size_mm: [4.0, 15.0]}}
  # slice-thickness insert: plastic block with two crossed water ramps; ramp sections in (y, z)
  - {type: prism, label: slice-thickness block, section: {type: rectangle, size_mm: [120.0, 14.0]},
     length_mm: 20.0, intensity: -0.95}
  - {type: prism, label: slice-thickness ramp top (rising with x), axis: x, length_mm: 120.0,
     centre_mm: [0.0, 3.0, 0.0], rotation_deg: [0.0, -5.710593137499643, 0.0], intensity: 0.95,
     section: {type: rectangle, size_mm: [2.0, 1.0]}}
  - {type: prism, label: slice-thickness ramp bottom (falling with x), axis: x, length_mm: 120.0,
     centre_mm: [0.0, -2.5, 0.0], rotation_deg: [0.0, 5.710593137499643, 0.0], intensity: 0.95,
     section: {type: rectangle, size_mm: [2.0, 1.0]}}
  # high-contrast resolution insert: plastic bar with water-filled hole arrays along z
  - {type: prism, label: resolution block, length_mm: 11.0, intensity: -0.95,
     section: {type: rectangle, centre_mm: [1.0, -39.0], size_mm: [84.0, 22.0]}}
  - {type: prism, label: row 1.1 mm, length_mm: 11.0, intensity: 0.95,
     section: {type: disk_array, centre_mm: [-17.535, -35.952], radius_mm: 0.55, pitch_mm: 2.2, n_x: 4, n_y: 4}}
  - {type: prism, label: col 1.1 mm, length_mm: 11.0, intensity: 0.95,
     section: {type: disk_array, centre_mm: [-10.645, -42.693], radius_mm: 0.55, pitch_mm: 2.2, n_x: 4, n_y: 4}}
  - {type: prism, label: row 1.0 mm, length_mm: 11.0, intensity: 0.95,
     section: {type: disk_array, centre_mm: [5.632, -35.557], radius_mm: 0.5, pitch_mm: 2.0, n_x: 4, n_y: 4}}
  - {type: prism, label: col 1.0 mm, length_mm: 11.0, intensity: 0.95,
     section: {type: disk_array, centre_mm: [12.128, -42.296], radius_mm: 0.5, pitch_mm: 2.0, n_x: 4, n_y: 4}}
  - {type: prism, label: row 0.9 mm, length_mm: 11.0, intensity: 0.95,
     section: {type: disk_array, centre_mm: [28.320, -36.248], radius_mm: 0.45, pitch_mm: 1.8, n_x: 4, n_y: 4}}
  - {type: prism, label: col 0.9 mm, length_mm: 11.0, intensity: 0.95,
     section: {type: disk_array, centre_mm: [34.613, -42.743], radius_mm: 0.45, pitch_mm: 1.8, n_x: 4, n_y: 4}}
