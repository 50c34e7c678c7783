name: pursuit-closed-loop-room
runner: pursuit
description: >
  Autonomous visual pursuit in the room: the drone is flown by the testbed's own perception, the
  chapter's CAMSHIFT tracker on the rendered QVGA front camera (320x240 at 20 fps, the AR.Drone
  1's video stream) feeding the joint EKF with navdata, and the pursuit controller of
  algorithms/control (yaw to bearing, tilt to distance, vertical speed to hold the person in the
  image; lost-target hold, search and take-over), 0.1 s from frame to command. The seed picks the
  person's walk among the five path kinds (path_mix; set it to [] and flight.world.path.kind to
  fly one). The scripted truth follower flies the same world beside it as the upper reference.
tags: [pursuit, closed-loop]
seed: 100
# tuning seeds: 0-4 (controller gains, benchmarks/tune_controller.py); evaluation seeds of the
# sweep pursuit-closed-loop: 100-109
tuning_seeds: [0, 1, 2, 3, 4]
config:
  mode: rendered
  reference: true
  sample_frames: 4
  path_mix: [straight, zigzag, random, stop_and_go, loop]
  flight:
    duration_s: 30.0
    pursuer: closed_loop
    world: {scene: room, 
            camera: {name: qvga-sim, width: 320, height: 240, fx: 275.0, fy: 275.0, cx: 159.5,
                     cy: 119.5, fps: 20.0},
            path: {length_m: 30.0, speed_mps: 1.0, area_half_size_m: 5.0}}
