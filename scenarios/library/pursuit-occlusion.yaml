name: pursuit-occlusion
runner: pursuit
description: >
  The person walks past a row of hedges; the follower flies 3 m to the right of the path, so the
  hedges hide the target for seconds at a time (Experiment IV's occlusion case). Two bystanders
  dressed like the target walk nearby.
tags: [pursuit, paper-table-3.1]
seed: 1
# tuning seeds: 1: the tracker was tuned on it (the seed-3 Experiment IV test says "not the seed
# the tracker was tuned on", 4cb8838). 3: that test's seed while the tracker was still being
# changed (545afbc changed the reported box after it). Seed 1 also chose the Staple-like
# tracker's loss and redetection settings (2026-12-24).
tuning_seeds: [1, 3]
config:
  flight:
    duration_s: 40.0
    world: {scene: park, path: {kind: stop_and_go, length_m: 50.0, speed_mps: 1.2},
            occluders: 6, occluder_offset_m: 1.5, occluder_spacing_m: 7.0, bystanders: 2}
    follower: {lateral_offset_m: 3.0, distance_m: 3.5}
