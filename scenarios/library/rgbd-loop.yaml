name: rgbd-loop
runner: rgbd_loop
description: >
  A 60 s RGB-D sequence (10 fps, 640x480) flown 1.15 times around the table-top of rgbd-orbit,
  radius and height varying, depth through the Carmine noise model (range to 4 m), and a real
  sensor's other faults (intrinsics and depth scale off by 0.5 %, exposure jitter, colour
  noise; realism: all 0 for the ideal sensor); tracked by
  the DVO-SLAM keyframe tracker with loop closure, without it (recent-window edges only) and as
  a bare odometry chain: ATE and end-point drift of each against the rendered truth.
tags: [reconstruction, rgbd, loop-closure, slow]
seed: 1
# nothing is tuned on this scenario: the loop-closure thresholds are DVO-SLAM's and the
# testbed's a-priori choices (KeyframeParams); development runs used other generator seeds.
tuning_seeds: []
config: {}
