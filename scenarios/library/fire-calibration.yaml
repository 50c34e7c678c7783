name: fire-calibration
runner: fire_benchmark
description: >
  The calibration set of chapter 2 (as T-1..T-3): two synthetic fire-and-smoke videos and an
  orange-balloon distractor over rendered backgrounds; parameters are tuned on this set only.
tags: [fire, calibration]
seed: 1
# tuning seeds: the calibration set QuickBlaze was tuned on is this set at seed 1 (fire-calibrate
# at seed 1).
tuning_seeds: [1]
config: {set: calibration, duration_s: 10.0, fps: 15.0}
