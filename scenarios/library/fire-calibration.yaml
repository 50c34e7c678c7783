name: fire-calibration
runner: fire_benchmark
description: >
  The calibration set of chapter 2 (as T-1..T-3): two synthetic fire-and-smoke videos and an
  orange-balloon distractor over rendered backgrounds; parameters are tuned on this set only.
tags: [fire, calibration]
seed: 1
config: {set: calibration, duration_s: 10.0, fps: 15.0}
