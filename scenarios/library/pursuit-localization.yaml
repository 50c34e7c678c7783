name: pursuit-localization
runner: pursuit_localization
description: >
  One flight of chapter 3's Experiment I in the box-sensor mode (30 s zigzag at box noise
  lambda = 0.1): RMSE of the target in the robot frame for the joint EKF, sensor correction and
  no filter at one odometry noise level. The unit that `testbed sweep experiment-1` repeats over
  12 noise levels x 10 seeds.
tags: [pursuit, paper-fig-3.7, sweep-unit]
seed: 1
# tuning seeds: world seeds the joint EKF was fitted on (pursuit-ekf-fit); the run's seed is the
# world seed.
tuning_seeds: [1001, 1002, 1003, 1004]
config:
  flight:
    duration_s: 30.0
    world: {path: {kind: zigzag, length_m: 60.0}, navdata: {odometry_noise_level: 0.15}}
