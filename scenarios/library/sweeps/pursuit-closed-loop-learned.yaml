name: pursuit-closed-loop-learned
description: >
  The learning baseline beside the controller: the three closed-loop scenes (park, room,
  corridor) x the five path kinds x the 10 evaluation seeds of pursuit-closed-loop (100-109),
  flown by the PPO policy shipped in scenarios/params/pursuit_ppo_box.npz (testbed rl train:
  trained in the box-sensor environment on worlds of its own generators, never these seeds) and
  by the pursuit controller, each from the box sensor (box mode, the observation the policy
  was trained on) and from the rendered QVGA camera through the CAMSHIFT tracker (rendered
  mode), with the scripted truth follower in the same world as the upper reference. Flights are
  not recorded (record: false) and the three filters are not scored (evaluate: false).
scenarios: [pursuit-closed-loop-park, pursuit-closed-loop-room, pursuit-closed-loop-corridor]
seeds: {start: 100, count: 10}
set: {path_mix: [], record: false, sample_frames: 0, evaluate: false}
cases:
  - {flight.pursuer: learned, mode: box}
  - {flight.pursuer: closed_loop, mode: box}
  - {flight.pursuer: learned, mode: rendered}
  - {flight.pursuer: closed_loop, mode: rendered}
grid:
  flight.world.path.kind: [straight, zigzag, random, stop_and_go, loop]
report:
  - x: flight.world.path.kind
    metrics: [closed_loop.in_view_fraction, closed_loop.reference_scripted.in_view_fraction]
    labels: [pursuer, scripted truth follower]
    xlabel: path kind
    ylabel: fraction of frames with the person in view
    title: PPO policy and controller, box and rendered mode, 95 % intervals
