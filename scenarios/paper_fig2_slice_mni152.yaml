# The paper's Experiment 2 with slice physics (scenarios/paper_fig2_slice.yaml:
# the same motion, tracker, seed and estimators) on the MNI152 brain
# (phantoms/mni152.yaml, slice1 at z = 18 mm through the lateral ventricles),
# T1-weighted SPGR (TR 5 ms, 15 deg, TE 2 ms), scored inside the brain
# (metrics.mask: object, the default for mni152) with GM/WM/CSF regions.
# Beside results/paper_fig2_slice it shows whether the estimators' ranking
# changes on anatomy (results/through_plane_discussion.md).
name: paper_fig2_slice_mni152
seed: 0
phantom: mni152
image:
  n: 256
  fov_mm: 250.0
acquisition:
  n_spokes: 804          # twice the pi/2 N Nyquist count: 4 s at TR 5 ms
  tr_ms: 5.0
  ordering: golden
  physics: slice         # the brain's slice 1, 5 mm, tracked in 3D
  slice_thickness_mm: 5.0
  slice_position: slice1
  slice_profile: rectangular
  flip_angle_deg: 15.0
  te_ms: 2.0
recon:
  method: adjoint
  density: ramp
motion:
  - type: shake
    amplitude_deg: 6.0
    onset_s: 0.3
    duration_s: 2.0
    translation_mm: [3.0, 1.0, 0.0]
  - type: nod
    amplitude_deg: 4.0
    onset_s: 1.5
    duration_s: 2.0
    translation_mm: [0.0, 1.5, 1.0]
  - type: drift
    rate_mm_per_s: [0.5, 0.0, 0.0]
  - type: sinusoid
    amplitude_mm: [0.0, 0.5, 0.0]
    frequency_hz: 0.25
tracker:
  sigma_mm: 0.1
  sigma_vectors: 0.1
estimators:              # panel order of comparison.png: as in the paper, then none
  - oracle
  - kind: hankel
    params: {window: 30}
  - static
  - ukf
  - none
