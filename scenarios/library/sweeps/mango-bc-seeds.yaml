name: mango-bc-seeds
description: >
  The counting bar's sets (validation sets 0-2) with methods B and C on three simulated
  orchards, seeds 1-3, each calibrated on its own calibration set: how F1 and % fruit
  predicted vary with the orchard and the methods' random draws. About 15-25 min per seed on 2
  cores (20 images per set).
scenarios: [mango-counting]
seeds: {start: 1, count: 3}
set: {methods: [B, C], sets: ["0", "1", "2"]}
report:
  - x: seed
    metrics: [bar.0.B.f1, bar.1.B.f1, bar.2.B.f1, bar.0.C.f1, bar.1.C.f1, bar.2.C.f1]
    labels: [B set 0, B set 1, B set 2, C set 0, C set 1, C set 2]
    ylabel: count F1
    title: methods B and C, F1 per seed (bar 0.68)
  - x: seed
    metrics: [bar.0.B.fruit_predicted, bar.1.B.fruit_predicted, bar.2.B.fruit_predicted,
              bar.0.C.fruit_predicted, bar.1.C.fruit_predicted, bar.2.C.fruit_predicted]
    labels: [B set 0, B set 1, B set 2, C set 0, C set 1, C set 2]
    ylabel: fruit predicted [fraction of the manual count]
    title: methods B and C, count per seed (bar 0.85-1.15)
