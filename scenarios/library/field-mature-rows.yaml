name: field-mature-rows
runner: field_segmentation
description: >
  Chapter 4, Experiments II and III on the simulated field: six rows of mature pineapple plants
  (fruit colour within Delta E 11 of the leaves), the robot's 720x480 camera driving along each
  row; train on rows 0, 1, 3, 4, 5 and test on row 2 (as 4.3.2: rows 1, 2, 4, 5, 6 / row 3).
  Fig. 4.6 (accuracy against N with and without CRF, crown in and out of the fruit) and Table
  4.1 (proposed vs sparse keypoints vs colour), with overlays like Fig. 4.9.
tags: [segmentation, paper-table-4.1, paper-fig-4.6, slow]
seed: 1
# tuning seeds: Table 4.1's N compared on seeds 1-4 and checked on 5-8 (field-mature-seeds), N = 2
# kept in view of both; CRF, padding, unary and select_neighbours trials on 1, 2, 5 and 6 (session
# notes of 2026-12-17).
tuning_seeds: [1, 2, 3, 4, 5, 6, 7, 8]
config:
  world: {stage: mature, rows: 6, plants_per_row: 8}
  train_rows: [0, 1, 3, 4, 5]
  test_rows: [2]
  frames_per_row: 8
  test_frames_per_row: 20
  stride: 12
  targets: [fruit, fruit+crown]
