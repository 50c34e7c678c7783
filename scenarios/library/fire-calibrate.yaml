name: fire-calibrate
runner: fire_calibrate
description: >
  Tunes QuickBlaze on the fire-calibration videos only (grid over colour balance, R_T, I_T, F_T, the smoke colour T,
  tau and Omega_threshold): every fire detected, no distractor frame flagged, smallest mean delay.
  Writes quickblaze.yaml, which is then frozen for fire-benchmark.
tags: [fire, calibration, slow]
seed: 1
# tuning seeds: QuickBlaze's frozen parameters (scenarios/params/quickblaze.yaml) were chosen by
# this run at seed 1 (the file's header; session notes of 2026-12-13/14).
tuning_seeds: [1]
config: {duration_s: 10.0, fps: 15.0}
