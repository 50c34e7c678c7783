name: pursuit-indoor-corridor
runner: pursuit
description: >
  A long corridor with doors and columns; the person walks its length with stops, the drone
  follows 3.5 m behind.
tags: [pursuit, paper-fig-3.9]
seed: 1
config:
  flight:
    duration_s: 30.0
    world: {scene: corridor, path: {kind: stop_and_go, length_m: 30.0, speed_mps: 1.1}}
    follower: {distance_m: 3.5}
