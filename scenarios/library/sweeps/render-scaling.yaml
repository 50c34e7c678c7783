name: render-scaling
description: >
  Eight rendered pursuit flights (pursuit-demo shortened to 6 s: 120 frames rendered at
  640x480 on Mesa's software renderer, CAMSHIFT tracking and the three localizers each), seeds
  1-8. The sweep benchmarks/bench_sweep.py times with 1 and 2 workers to measure how a
  rendering-heavy sweep scales.
scenarios: [pursuit-demo]
seeds: {start: 1, count: 8}
set: {flight.duration_s: 6.0}
report:
  - x: seed
    metrics: [tracker.otb.success_auc, tracker.experiment_iv.correct_fraction]
    title: tracking quality per seed
