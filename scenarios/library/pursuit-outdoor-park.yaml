name: pursuit-outdoor-park
runner: pursuit
description: >
  Experiment III's outdoor setting: a park with trees, benches and blob shadows; the person walks
  random waypoints for a minute among two bystanders, the drone follows with the outdoor limits
  (20 deg, 1 m/s, 200 deg/s). The benchmark flight.
tags: [pursuit, benchmark]
seed: 1
config:
  flight:
    duration_s: 60.0
    world: {scene: park, drone: outdoor, bystanders: 2,
            path: {kind: random, length_m: 80.0, speed_mps: 1.3, area_half_size_m: 10.0}}
