name: pursuit-straight
runner: pursuit
description: >
  The AR.Drone follows a person walking a straight line across the park at 1.2 m/s; the
  scripted follower keeps 4 m behind. Rendered 640x480 front camera at 20 fps.
tags: [pursuit, smoke]
seed: 1
config:
  flight:
    duration_s: 30.0
    world: {scene: park, path: {kind: straight, length_m: 40.0, speed_mps: 1.2}}
