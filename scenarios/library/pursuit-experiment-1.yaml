name: pursuit-experiment-1
runner: pursuit_experiment1
description: >
  Experiment I of chapter 3 (Fig. 3.7) in the box-sensor mode: odometry noise 0-110 % in 10 %
  steps (plus 15 %) at box noise lambda = 0.1, 10 seeded flights per level; RMSE of the target
  in the robot frame for the joint EKF, sensor correction and no filter, 95 % intervals, and
  the paired test at 15 %.
tags: [pursuit, paper-fig-3.7, slow]
seed: 1
# tuning seeds: world seeds the joint EKF was fitted on (pursuit-ekf-fit); this scenario flies
# world seeds seed .. seed + seeds - 1.
tuning_seeds: [1001, 1002, 1003, 1004]
config:
  seeds: 10
  flight: {duration_s: 30.0, world: {path: {kind: zigzag, length_m: 60.0}}}
