name: pursuit-zigzag
runner: pursuit
description: >
  The person zigzags (2 m amplitude, 8 m period) across the park at 1.4 m/s; the follower turns
  with it, so the target moves across the image and changes scale.
tags: [pursuit]
seed: 1
config:
  flight:
    duration_s: 30.0
    world: {scene: park, path: {kind: zigzag, length_m: 45.0, speed_mps: 1.4, zigzag_amplitude_m: 2.0}}
