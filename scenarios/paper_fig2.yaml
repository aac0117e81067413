# The paper's Experiment 2 (its Fig. 2): simulated prospective motion correction
# of a 2D radial acquisition of the ACR phantom, comparing the Hankel estimator
# with the static per-sample fit and the random-walk UKF, against the oracle
# (the gold standard) and no correction.
#
# The paper does not give its trajectory. We chose motion that lasts through
# the whole 4 s acquisition, so that every spoke depends on the estimator, and
# that mixes what a head does in a scanner:
# - an in-plane head shake of 6 degrees (about z, the head-foot axis) with the
#   head's centre moving 3 mm, 0.3-2.3 s;
# - a through-plane nod of 4 degrees (about x), 1.5-3.5 s, which the trackers
#   see and the estimators must separate from the in-plane motion;
# - a slow in-plane drift of 0.5 mm/s (settling into the head rest);
# - breathing: 0.5 mm anterior-posterior at 0.25 Hz.
# The tracker is the paper's: corresponding points and orientation vectors
# with sigma = 0.1 mm on every coordinate, one sample per spoke, delivered one
# spoke late; the reference geometry is the first (noisy) measurement.
name: paper_fig2
seed: 0
phantom: acr_slice1
image:
  n: 256
  fov_mm: 250.0
acquisition:
  n_spokes: 804          # twice the pi/2 N Nyquist count: 4 s at TR 5 ms
  tr_ms: 5.0
  ordering: golden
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
