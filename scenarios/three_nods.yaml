# Three head movements separated by still time, for the estimators' accuracy
# during and after motion: an in-plane shake, a through-plane nod that moves
# the head's centre in-plane, and a shake back. 804 spokes, TR 5 ms: 4 s.
name: three_nods
seed: 2
phantom: acr_slice1
image:
  n: 256
  fov_mm: 250.0
acquisition:
  n_spokes: 804
  tr_ms: 5.0
  ordering: golden
motion:
  - type: shake
    amplitude_deg: 4.0
    onset_s: 0.3
    duration_s: 0.8
    translation_mm: [1.5, 0.5, 0.0]
  - type: nod
    amplitude_deg: 5.0
    onset_s: 1.5
    duration_s: 0.8
    translation_mm: [0.0, 2.0, 1.0]
  - type: shake
    amplitude_deg: -3.0
    onset_s: 2.7
    duration_s: 0.8
    hold_s: 0.2
    translation_mm: [-1.0, 1.0, 0.0]
tracker:
  sigma_mm: 0.1
  sigma_vectors: 0.1
estimators:
  - oracle
  - none
  - static
  - kind: hankel
    params: {window: 30}
  - ukf
  - kalman_cv
