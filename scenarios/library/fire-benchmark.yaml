name: fire-benchmark
runner: fire_benchmark
description: >
  The benchmark of chapter 2 (as Table 2.2): 20 synthetic videos with flame and/or smoke
  (flame-only, smoke-only, both; day and night; indoor and outdoor; 1-20 m) and 10 distractor
  videos; Tables 2.3-2.5 for QuickBlaze and the two single-stream detectors.
tags: [fire, paper-table-2.3, slow]
seed: 2
config: {set: benchmark, duration_s: 10.0, fps: 15.0}
