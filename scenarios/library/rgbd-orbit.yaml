name: rgbd-orbit
version: 1
runner: rgbd_orbit
description: >
  A camera orbits a small textured table-top scene; each frame is rendered as RGB, depth in
  metres and per-pixel labels, written as a TUM RGB-D recording with the true trajectory, and
  read back. The metrics check that the recording reproduces poses, depth and colour, and that
  the rendered truth is geometrically consistent.
tags: [smoke, rgbd, foundation]
seed: 1
config:
  camera: {width: 640, height: 480, fovy_deg: 45.0}
  orbit: {frames: 48, fps: 30.0, radius_m: 1.6, height_m: 0.9, sweep_deg: 360.0}
  scene: {objects: 6, spread_m: 0.6}
