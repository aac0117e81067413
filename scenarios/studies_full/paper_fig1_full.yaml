# The ALL-WINDOWS version of scenarios/studies/paper_fig1.yaml: the ten windows
# w = 10, 20, ..., 100 (that file runs seven of them). It is not run by
# `mrisim figures`; run it with
# `mrisim study scenarios/studies_full/paper_fig1_full.yaml`.
#
# Experiment 1 of the paper (its Fig. 1): how the Hankel window w and the UKF's
# random-walk variance nu trade prediction error against jitter in the
# motion-free time (MFT). Tracking only, no imaging: `mrisim study` (run_study).
#
# The paper used a real electromagnetic-tracker recording of a volunteer told
# when to move. We have no such recording. Two stand-ins:
# - `episodes`: movements from mrisim's motion models, written out below, each
#   followed by 15-20 s of MFT;
# - `replayed`: scenarios/traces/example_trace.csv through the `replay`
#   component. That trace is SYNTHETIC too (mrisim.motion.volunteer_trace, see
#   scenarios/traces/README.md), not a recording: it exercises the CSV path a
#   real recording would take.
#
# Timing: one tracker sample per 20 ms "spoke" (50 Hz, a common rate of
# optical and electromagnetic head trackers), delivered one period late, so the
# estimators predict one sample ahead. At 20 ms the swept windows w = 10..100
# span 0.2-2 s, the time scale of a head movement (1-4 s here); at the 5 ms of
# Experiment 2 they would span only 50-500 ms and the study would cost 4x more
# steps for the same minutes of trace.
#
# Cost: 22 settings x 2 traces x 5001 samples. With the active-set Hankel
# solver `python benchmarks/bench_study.py --study
# scenarios/studies_full/paper_fig1_full.yaml --only hankel` estimated 290 CPU s
# for the ten windows (about 2.5 minutes on 2 cores; 1890 CPU s with the first
# version of that solver); with the ADMM it was about 1.5 s per sample, some
# 4 CPU hours.
name: paper_fig1_full
seed: 20240601
duration_s: 100.0        # length of each trace (s): 5001 samples at 20 ms (see below)
tracker:
  period_ms: 20.0        # one sample per 20 ms "spoke" (see below)
  latency_ms: 20.0       # one period: horizon 1
  sigma_mm: 0.1          # noise on each point coordinate (mm), as in the paper
  sigma_vectors: 0.01    # noise on each unit orientation-vector coordinate
traces:
  - name: episodes
    description: >-
      synthetic, from mrisim's motion models: six movements (nods about x,
      in-plane shakes, a tilt about y, a resettling step to a new pose), each
      followed by 11-15 s of motion-free time
    motion:
      - {type: nod, axis: x, onset_s: 5.0, duration_s: 2.0, amplitude_deg: 2.0,
         translation_mm: [0.0, 1.0, 0.5]}
      - {type: shake, axis: z, onset_s: 20.0, duration_s: 3.0, hold_s: 1.0,
         amplitude_deg: 1.5, translation_mm: [1.0, 0.5, 0.0]}
      - {type: step, onset_s: 37.0, ramp_s: 1.5, rot_deg: [0.3, -0.2, 0.5],
         translation_mm: [0.5, -0.8, 0.3]}
      - {type: nod, axis: y, onset_s: 52.0, duration_s: 1.5, amplitude_deg: -2.5,
         translation_mm: [0.4, 0.0, 0.0]}
      - {type: nod, axis: x, onset_s: 67.0, duration_s: 4.0, hold_s: 0.5,
         amplitude_deg: -1.5, translation_mm: [0.0, -1.0, -0.6]}
      - {type: shake, axis: [0.3, 0.2, 1.0], onset_s: 84.0, duration_s: 2.5,
         amplitude_deg: 3.0, translation_mm: [-1.2, 0.8, 0.0]}
  - name: replayed
    description: >-
      the first 100 s of scenarios/traces/example_trace.csv replayed (PCHIP
      between its 10 Hz samples); SYNTHETIC (mrisim.motion.volunteer_trace),
      not a recording
    motion:
      - {type: replay, file: ../traces/example_trace.csv, interpolation: pchip}
references:
  - static
sweeps:
  - estimator: hankel
    param: window          # w, past sample periods (even)
    values: {range: [10, 101, 10]}
  - estimator: ukf
    param: nu              # random-walk variance per period (rad^2 and mm^2)
    values: {logspace: [-10, 0, 11]}
tracking_plots:
  hankel: [10, 60]
  ukf: [1.0e-8, 1.0e-2]
criteria:
  still_deg_per_s: 0.01    # true speeds below these count as still
  still_mm_per_s: 0.01
  min_still_s: 3.0         # shorter pauses (a hold at a nod's peak) are movement
  settle_s: 2.0            # excluded from the MFT after each movement
  warmup_s: 3.0            # excluded at the start: longer than w = 100 (2 s) plus latency
  # converged: the smoothed error to the noise-free tracker's pose stays within
  # these to the next movement (2 sigma of the tracker noise; it must allow for
  # the ~0.05-0.1 mm by which the SO(3)-constrained fit of the UKF and the
  # projected linear fit differ when the reference is the first noisy sample)
  convergence_tol_mm: 0.2
  convergence_tol_deg: 0.2
  convergence_smooth_s: 1.0   # centred moving average of the error vector (s)
