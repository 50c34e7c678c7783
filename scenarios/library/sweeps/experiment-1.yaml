name: experiment-1
description: >
  Chapter 3's Experiment I (Fig. 3.7) as a sweep: one box-sensor flight (pursuit-localization,
  30 s zigzag at box noise lambda = 0.1) per odometry noise level 0-110 % in 10 % steps and per
  seed 1-10; the report plots the RMSE of the target in the robot frame of the joint EKF, sensor
  correction and no filter against the noise level with 95 % intervals over the seeds. Seed s
  flies the same flight as pursuit-experiment-1's (s - 1)-th flight of each level.
scenarios: [pursuit-localization]
seeds: {start: 1, count: 10}
set: {plot: false}
grid:
  flight.world.navdata.odometry_noise_level: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1]
report:
  - x: flight.world.navdata.odometry_noise_level
    metrics: [rmse_m.joint, rmse_m.sensor_correction, rmse_m.no_filter]
    labels: [joint EKF, sensor correction, no filter]
    xlabel: odometry noise [fraction of the true speed]
    ylabel: RMSE of target position, robot frame [m]
    title: Experiment I (as Fig. 3.7), mean over 10 seeds, 95 % intervals
