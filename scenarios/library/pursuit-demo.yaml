name: pursuit-demo
runner: pursuit
description: >
  The main demo: 20 s of pursuit in the park past hedges that hide the person, with look-alike
  bystanders. Rendered front camera, CAMSHIFT tracker with redetection initialised from the first
  frame, joint EKF and both baselines on its boxes; the report shows the trajectories in the robot
  frame and sample frames with the truth (yellow) and tracker (magenta) boxes.
tags: [pursuit, demo, smoke]
seed: 2
config:
  sample_frames: 5
  flight:
    duration_s: 20.0
    world: {scene: park, path: {kind: stop_and_go, length_m: 30.0, speed_mps: 1.2},
            occluders: 3, occluder_offset_m: 1.5, occluder_spacing_m: 7.0, bystanders: 2}
    follower: {lateral_offset_m: 3.0, distance_m: 3.5}
