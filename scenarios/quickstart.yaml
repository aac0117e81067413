# The default scenario: one nod with still time before and after, corrected by
# the oracle (the gold standard), not at all, and by the static per-sample fit.
# 402 golden-angle spokes (pi/2 * 256), TR 5 ms: a 2 s acquisition.
name: quickstart
seed: 1
phantom: acr_slice1
image:
  n: 256          # matrix N x N
  fov_mm: 250.0
acquisition:
  n_spokes: 402
  tr_ms: 5.0
  ordering: golden
recon:
  method: adjoint
  density: ramp
motion:
  # The nod is about z, in-plane for this axial slice, so that the 2D image
  # sees it; the head's centre moves with it. Still 0-0.5 s and 1.5-2 s.
  - type: nod
    axis: z
    amplitude_deg: 5.0
    onset_s: 0.5
    duration_s: 1.0
    translation_mm: [2.0, 3.0, 0.0]
tracker:
  sigma_mm: 0.1         # noise on each point coordinate (mm)
  sigma_vectors: 0.01   # noise on each unit orientation-vector coordinate
  # period_ms and latency_ms default to one TR: one sample per spoke, one spoke late
estimators:
  - oracle
  - none
  - static
