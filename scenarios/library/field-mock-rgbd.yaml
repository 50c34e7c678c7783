name: field-mock-rgbd
runner: field_mock
description: >
  The mock pineapple field of 6.3.1 (4 m x 2 m bed, fruits A and B about 2 m apart, Table 6.1
  sizes) filmed by a hand-held PrimeSense Carmine 1.09 model (640x480, 30 fps, 0.35-1.4 m,
  depth noise growing with depth, quantised, dropouts at edges and on leaves) on a smooth path
  past both fruits; written as a TUM RGB-D recording with ground-truth trajectory, fruit
  ellipsoids and label images.
tags: [segmentation, reconstruction, rgbd]
seed: 1
# tuning seeds: the pipeline's defaults were chosen on seed 1: constant TSDF weights, BIC cleanup,
# SIFT fit from MSAC, 400 frames, the keyframe rule (session note of 2026-12-14).
tuning_seeds: [1]
config:
  frames: 400
