name: pursuit-aerial-leave-fov
runner: pursuit
description: >
  pursuit-aerial with an operator who looks away: every 10 s the gimballed camera turns 1 rad
  off the person for 2 s, so the target leaves the view and comes back (Experiment IV's
  leave-view case from above: its false-box column needs frames without the target).
tags: [pursuit, paper-table-3.1, real-like]
seed: 1
# tuning seeds: none (the scene is pursuit-aerial's; the figures of issue 23 use seed 51).
tuning_seeds: []
config:
  flight:
    duration_s: 40.0
    world:
      scene: park
      ground: paving
      drone: {camera_pitch_rad: 0.67}
      start_distance_m: 15.0
      start_altitude_m: 12.0
      path: {kind: random, length_m: 50.0, speed_mps: 1.3, area_half_size_m: 12.0,
             start_pause_s: 1.0}
      person:
        clothing: {shirt: [0.5, 0.5, 0.5], trousers: [0.25, 0.25, 0.27]}
      camera_gimbal: true
      companions: 2
      companion_offset_m: 1.1
      bystanders: 2
      camera_noise_sigma: 3.0
      camera_shake_rad: 0.004
      motion_blur_px: 1.5
      jpeg_quality: 50
    follower: {distance_m: 15.0, altitude_m: 12.0, lateral_offset_m: 0.0, min_distance_m: 9.0,
               sloppiness: 0.4, look_away_every_s: 10.0, look_away_s: 2.0, look_away_rad: 1.0}
