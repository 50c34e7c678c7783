name: pursuit-aerial
runner: pursuit
description: >
  What real drone footage shows (issue 23; UAV123's group and person sequences): the camera looks
  down 38 deg from 12 m, 15 m behind a person in grey on grey paving, so the person is 12-16 px
  wide and 45-55 px tall; two companions in look-alike clothes walk beside the target, two more
  people cross; a gimballed camera with shake, motion blur, sensor noise and JPEG compression
  at quality 50 (the joint EKF models a fixed camera: no localization on this flight).
  Experiment IV and the tracker benchmark on the hard case.
tags: [pursuit, benchmark, real-like]
seed: 1
# tuning seeds: 5 and 1001-1003 were looked at while the scene was designed (its altitude,
# distance and compression were changed after the trackers' scores at 1001-1002, to make the
# scene about as hard as the real sequences); 31: two tracker changes were tried on its
# recording and dropped; 41: looked at while the redetection cadence (redetect_every, chosen
# on pursuit-occlusion / pursuit-leave-fov seed 1) was set. Issue 23's figures use 51.
tuning_seeds: [5, 31, 41, 1001, 1002, 1003]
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
               sloppiness: 0.4}
