name: pursuit-leave-fov
runner: pursuit
description: >
  A distracted operator: every 8 s the follower turns 60 deg away from the target for 2.5 s, so
  the target leaves the field of view and comes back (Experiment IV's leave-view case); the
  person walks random waypoints.
tags: [pursuit, paper-table-3.1]
seed: 1
# tuning seeds: 1: the tracker was tuned on it (the seed-3 Experiment IV test says "not the seed
# the tracker was tuned on", 4cb8838). 3: that test's seed while the tracker was still being
# changed (545afbc changed the reported box after it). Seed 1 also chose the Staple-like
# tracker's loss and redetection settings (2026-12-24); 31: its false boxes were looked at
# (nothing changed after).
tuning_seeds: [1, 3, 31]
config:
  flight:
    duration_s: 40.0
    world: {scene: park, path: {kind: random, length_m: 60.0, speed_mps: 1.0, area_half_size_m: 7.0}}
    follower: {look_away_every_s: 8.0, look_away_s: 2.5, look_away_rad: 1.05, sloppiness: 0.2}
