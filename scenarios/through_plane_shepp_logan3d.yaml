# The through_plane scenario (scenarios/through_plane.yaml: the same motion, tracker and
# estimators) on the 3D Shepp-Logan head (phantoms/shepp_logan3d.yaml, slice1 at z = -25 mm through the
# ventricles and small ellipsoids), scored inside the
# head (metrics.mask: object, its default).
# mrisim figures runs it into results/through_plane_shepp_logan3d/ beside results/through_plane/
# (results/through_plane_discussion.md).
name: through_plane_shepp_logan3d
seed: 5
phantom: shepp_logan3d
image:
  n: 256
  fov_mm: 250.0
acquisition:
  n_spokes: 804
  tr_ms: 5.0
  ordering: golden
  physics: slice
  slice_thickness_mm: 5.0
  slice_position: slice1
  slice_profile: rectangular
  flip_angle_deg: 15.0
  te_ms: 2.0
recon:
  method: adjoint
  density: ramp
motion:
  - type: nod
    axis: x
    amplitude_deg: 4.0
    onset_s: 0.3
    duration_s: 1.2
    translation_mm: [0.0, 1.5, 2.0]
  - type: nod
    axis: x
    amplitude_deg: -3.0
    onset_s: 1.8
    duration_s: 0.8
    translation_mm: [0.0, -1.0, -1.5]
  - type: nod
    axis: x
    amplitude_deg: 5.0
    onset_s: 2.8
    duration_s: 1.1
    translation_mm: [0.0, 2.0, 2.5]
  - type: drift
    rate_deg_per_s: [0.0, 0.5, 0.0]
tracker:
  sigma_mm: 0.1
  sigma_vectors: 0.1
estimators:
  - oracle
  - none
  - static
  - ukf
  - kalman_cv
  - kind: hankel
    params: {window: 30}
