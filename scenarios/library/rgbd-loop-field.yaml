name: rgbd-loop-field
runner: rgbd_loop
description: >
  The mock pineapple field of 6.3.1 walked twice round its bed in 60 s (10 fps, 640x480) with
  the Carmine 1.09 (0.35-1.4 m, its depth noise) and a real sensor's other faults (intrinsics
  and depth scale off by 0.5 %, exposure jitter, colour noise); tracked by the DVO-SLAM keyframe
  tracker with loop closure, without it and as a bare odometry chain: ATE and end-point drift
  against the rendered truth.
tags: [reconstruction, rgbd, loop-closure, slow]
seed: 1
# seed 2 chose the tracker's default motion prior (constant velocity; confirmed on seed 4):
# KeyframeParams.motion_prior. The loop-closure thresholds were set on none of its seeds.
tuning_seeds: [2]
config:
  world: mock-field
  path: {laps: 2.0}
