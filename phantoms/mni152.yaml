# The MNI152 brain for mrisim: the ICBM152 2009a nonlinear symmetric templates that
# nilearn ships inside its package (read there, never downloaded or copied here).
#
# Format and tissue model: see mrisim/phantom/mni152.py; relaxation values and their
# sources in mrisim/phantom/tissue.py; the template's citation and terms in
# docs/phantoms.md. Frame: MNI space (x right, y anterior, z superior, mm); motion
# rotates the head about MNI (0, 0, 0).
#
# slice1 (z = 18 mm) cuts the bodies of the lateral ventricles, the caudate heads
# and the cortex around them: a millimetre through the slab changes which gyri,
# sulci and how much ventricle it cuts.
name: mni152
dimensions: 3
kind: mni152
description: >-
  ICBM152 2009a brain (nilearn's templates): GM, WM and CSF with PD, T1 and T2 at
  3 T and the scenario's spoiled gradient-echo contrast.
field_strength_t: 3.0
slices:
  slice1: 18.0
  basal_ganglia: 4.0
  centrum_semiovale: 35.0
