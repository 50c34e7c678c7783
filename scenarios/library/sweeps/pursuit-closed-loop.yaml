name: pursuit-closed-loop
description: >
  The autonomous-pursuit bar: the three closed-loop scenes (park, room, corridor) x the five
  path kinds x 10 evaluation seeds (100-109; the controller was tuned on seeds 0-4), each a 30 s
  flight from the rendered QVGA camera and navdata only, with the scripted truth follower in the
  same world as the upper reference. Goal: the person in view on >= 95 % of the frames and no
  crash, on every flight. Flights are not recorded here (record: false): the 150 flights took
  26 minutes on 2 cores (2026-12-24); each scenario run alone records its flight.
scenarios: [pursuit-closed-loop-park, pursuit-closed-loop-room, pursuit-closed-loop-corridor]
seeds: {start: 100, count: 10}
set: {path_mix: [], record: false, sample_frames: 0}
grid:
  flight.world.path.kind: [straight, zigzag, random, stop_and_go, loop]
report:
  - x: flight.world.path.kind
    metrics: [closed_loop.in_view_fraction, closed_loop.reference_scripted.in_view_fraction,
              closed_loop.tracked_fraction]
    labels: [controller, scripted truth follower, tracked (IoU >= 0.5)]
    xlabel: path kind
    ylabel: fraction of frames
    title: Closed-loop pursuit, mean over scenes and seeds, 95 % intervals
