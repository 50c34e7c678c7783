name: pursuit-indoor-room
runner: pursuit
description: >
  Experiment II's indoor setting: a large room with tables, shelves and pillars; the person
  walks a loop at 1 m/s and the drone follows with the indoor limits (12 deg, 0.7 m/s, 100 deg/s).
tags: [pursuit, paper-fig-3.9]
seed: 1
config:
  flight:
    duration_s: 30.0
    world: {scene: room, path: {kind: loop, length_m: 30.0, speed_mps: 1.0, area_half_size_m: 6.0}}
    follower: {distance_m: 3.5}
