name: fire-benchmark
runner: fire_benchmark
description: >
  The benchmark of chapter 2 (as Table 2.2): 20 synthetic videos with flame and/or smoke
  (flame-only, smoke-only, both; day and night; indoor and outdoor; 1-20 m) and 10 distractor
  videos; Tables 2.3-2.5 for QuickBlaze and the two single-stream detectors.
tags: [fire, paper-table-2.3, slow]
seed: 2
# tuning seeds: 2: the bar fell short here (7 of 20 fires), then the smoke grid was widened (T,
# tau down to 6) and growth.repeat_windows added (99de463). 1: its videos (seed * 1000 + i) and
# backgrounds share their seeds with the calibration set (fire-calibration at seed 1) and with
# the calibration and hard sets fire-calibrate-real chose today's parameters on (seed 1).
# Seeds 11 and 12 were reported with the parameters before; 13 is the first with today's.
tuning_seeds: [1, 2]
config: {set: benchmark, duration_s: 10.0, fps: 15.0}
