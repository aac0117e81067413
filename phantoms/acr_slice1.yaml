# ACR-style model of slice 1 of the ACR large MRI phantom, for mrisim.
#
# Format: see the docstring of mrisim/phantom/phantom2d.py. Lengths in mm, angles in
# degrees; scanner frame x right, y up (the displayed image's top is +y).
# Intensities ADD: each shape adds its intensity to what lies under it.
#
# Where the numbers come from (shared/REFERENCES.md unless said otherwise):
# - Water: 190 mm inner diameter (ACR large-phantom overview) -> radius 95 mm,
#   net intensity 1.0 (the 0.95 below plus the wall disk's 0.05 under it).
# - Acrylic wall: 6 mm thick ring (outer radius 101 mm; thickness not
#   confirmed). Acrylic (and the plastic of the inserts) is given a net
#   intensity of 0.05: solid plastic gives almost no MR signal, and a faint
#   level keeps the outline and the inserts visible against the background 0.
# - Resolution insert: six 4x4 hole arrays, holes 1.1, 1.0, 0.9 mm in
#   diameter, centre pitch twice the diameter (plain 4x4 grids; the real
#   stagger is not confirmed). Array centres are pylinac's MRSlice1Module ROI
#   centres (distance at angle, 0 deg = right, +90 deg = DOWN in the image),
#   converted to y up: x = r cos(a), y = -r sin(a):
#     row 1.1: 40 mm at 116 deg -> (-17.535, -35.952)
#     col 1.1: 44 mm at 104 deg -> (-10.645, -42.693)
#     row 1.0: 36 mm at  81 deg -> (  5.632, -35.557)
#     col 1.0: 44 mm at  74 deg -> ( 12.128, -42.296)
#     row 0.9: 46 mm at  52 deg -> ( 28.320, -36.248)
#     col 0.9: 55 mm at  51 deg -> ( 34.613, -42.743)
#   The holes are drilled in a plastic block and filled with water, so they
#   show bright on dark. Block size is a model choice (not from a drawing):
#   84 x 22 mm, x -41..43, y -50..-28, enclosing all arrays; its left edge at
#   x = -41 mm puts pylinac's "Row Reference" ROI (58 mm at 135 deg ->
#   (-41.0, -41.0)) on a water/plastic edge, which that ROI appears to need.
# - Slice-thickness insert: a plastic block (120 x 14 mm at the centre; size
#   a model choice) with two crossed 1:10 ramps cut as 1 mm slots. In-plane
#   they show as thin strips about 3 mm above and 2.5 mm below the centre
#   (pylinac: ROIs 100 x 3 mm at distance -3 and +2.5 along +90 deg = down).
#   Length 50 mm = 10 x the 5 mm slice of the ACR protocol; height 2 mm.
#   Their signal is "much lower than that of surrounding water" (ACR
#   guidance, as quoted by hazen) because the slot fills only part of the
#   slice: net intensity 0.4.
# - Slice-position bars: a pair of adjacent 25 mm bars (45-degree wedges) at
#   65 mm towards the top (pylinac: 2 x 25 mm ROIs at 65 mm, angles -90 +-2.5
#   deg -> x = +-2.84 mm). They show as dark (plastic) vertical bars in water:
#   4 mm wide each (model choice), centred at x = +-2.85 mm, y = 65 mm.
name: acr_slice1
description: >-
  ACR-style slice 1 of the ACR large MRI phantom: water disk in an acrylic
  wall, high-contrast resolution insert (1.1/1.0/0.9 mm hole arrays),
  slice-thickness ramps and slice-position bars.
regions:
  resolution_insert: [-24.0, 41.0, -49.0, -29.0]
  slice_thickness_insert: [-62.0, 62.0, -9.0, 9.0]
  slice_position_bars: [-12.0, 12.0, 50.0, 80.0]
shapes:
  # phantom body
  - {type: disk, label: acrylic wall (outer), radius_mm: 101.0, intensity: 0.05}
  - {type: disk, label: water, radius_mm: 95.0, intensity: 0.95}
  # slice-position bars (dark plastic in water)
  - {type: rectangle, label: slice-position bar left, centre_mm: [-2.85, 65.0],
     size_mm: [4.0, 25.0], intensity: -0.95}
  - {type: rectangle, label: slice-position bar right, centre_mm: [2.85, 65.0],
     size_mm: [4.0, 25.0], intensity: -0.95}
  # slice-thickness insert: plastic block with two water ramps
  - {type: rectangle, label: slice-thickness block, centre_mm: [0.0, 0.0],
     size_mm: [120.0, 14.0], intensity: -0.95}
  - {type: rectangle, label: slice-thickness ramp top, centre_mm: [0.0, 3.0],
     size_mm: [50.0, 2.0], intensity: 0.35}
  - {type: rectangle, label: slice-thickness ramp bottom, centre_mm: [0.0, -2.5],
     size_mm: [50.0, 2.0], intensity: 0.35}
  # high-contrast resolution insert: plastic block with water-filled hole arrays
  - {type: rectangle, label: resolution block, centre_mm: [1.0, -39.0],
     size_mm: [84.0, 22.0], intensity: -0.95}
  - {type: disk_array, label: row 1.1 mm, centre_mm: [-17.535, -35.952],
     radius_mm: 0.55, pitch_mm: 2.2, n_x: 4, n_y: 4, intensity: 0.95}
  - {type: disk_array, label: col 1.1 mm, centre_mm: [-10.645, -42.693],
     radius_mm: 0.55, pitch_mm: 2.2, n_x: 4, n_y: 4, intensity: 0.95}
  - {type: disk_array, label: row 1.0 mm, centre_mm: [5.632, -35.557],
     radius_mm: 0.5, pitch_mm: 2.0, n_x: 4, n_y: 4, intensity: 0.95}
  - {type: disk_array, label: col 1.0 mm, centre_mm: [12.128, -42.296],
     radius_mm: 0.5, pitch_mm: 2.0, n_x: 4, n_y: 4, intensity: 0.95}
  - {type: disk_array, label: row 0.9 mm, centre_mm: [28.320, -36.248],
     radius_mm: 0.45, pitch_mm: 1.8, n_x: 4, n_y: 4, intensity: 0.95}
  - {type: disk_array, label: col 0.9 mm, centre_mm: [34.613, -42.743],
     radius_mm: 0.45, pitch_mm: 1.8, n_x: 4, n_y: 4, intensity: 0.95}
