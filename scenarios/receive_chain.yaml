# The receive chain and hybrid correction: the paper's Experiment 2 (scenarios/paper_fig2.yaml:
# the same sequence, motion and tracker) recorded by an 8-channel array fixed in the scanner at
# a realistic SNR, each estimator's prospective image compared with its hybrid
# (prospective + retrospective) image.
#
# - Coils: eight birdcage-style rungs on a 180 mm circle about the head (docs/receive.md),
#   adjacent channels' noise correlated by 0.1, SENSE combination with the reference maps
#   (the coils at the reference pose, as a calibration scan before the motion measures them).
#   The head moves through the coils' profiles; no FOV update undoes that.
# - Noise: image SNR 40 (mean water signal over the noise std of the SENSE-combined adjoint
#   reconstruction, docs/conventions.md), the same realisation for every estimator (paired),
#   so the differences between estimators are not noise. The noise floor (the gold standard's
#   k-space with that noise) is in metrics.json; the oracle adds to it only the coil modulation.
# - Hybrid: after the scan every spoke's pose is re-estimated from all tracker samples by the
#   estimator's smooth step (RTS for ukf and kalman_cv, centred windows for hankel, the truth
#   for the oracle, the generic local fit for static and none) and the residual in-plane motion
#   corrected in the reconstruction. Pipe-Menon density weights, recomputed on the moved
#   spokes (the analytic ramp assumes evenly spread angles; golden-angle spokes are not).
# - Reconstruction: CG-SENSE with the Toeplitz normal operator (docs/receive.md, "Which
#   reconstruction, and why"), Tikhonov 0.03 (the default with thermal noise), for the
#   prospective images, the hybrid images and the gold standard alike.
name: receive_chain
seed: 0
phantom: acr_slice1
image:
  n: 256
  fov_mm: 250.0
acquisition:
  n_spokes: 804
  tr_ms: 5.0
  ordering: golden
  coils:
    count: 8
    radius_mm: 180.0
    noise_correlation: 0.1
  snr: 40.0
recon:
  method: cg               # iterative least squares (CG-SENSE) for prospective, hybrid and gold
  density: pipe_menon
  coil_combination: sense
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
retrospective:
  enabled: true
estimators:
  - oracle
  - kind: hankel
    params: {window: 30}
  - static
  - ukf
  - kalman_cv
  - none
