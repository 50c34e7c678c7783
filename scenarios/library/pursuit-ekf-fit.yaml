name: pursuit-ekf-fit
runner: pursuit_fit
description: >
  Fits the nine free parameters of the joint EKF (eta, rho1..rho8 of Eqs. 3.21-3.22) and the
  five of the sensor-correction baseline by L-BFGS-B on the mean RMSE of box-sensor training
  flights (seeds 1001-1004, disjoint from the evaluation seeds). Writes joint_ekf.yaml.
tags: [pursuit, fit, slow]
seed: 0
# tuning seeds: world seeds of the training flights (training_seeds offset by this run's seed, 0).
tuning_seeds: [1001, 1002, 1003, 1004]
config:
  training_seeds: [1001, 1002, 1003, 1004]
  noise_levels: [0.05, 0.15, 0.3, 0.1]
  flight: {duration_s: 20.0, world: {path: {kind: zigzag, length_m: 40.0}}}
  max_iterations: 8
