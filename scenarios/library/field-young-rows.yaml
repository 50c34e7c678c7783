name: field-young-rows
runner: field_segmentation
description: >
  Chapter 4, Experiment I on the simulated field: rows of young pineapple plants (no fruit); the
  robot's 720x480 camera drives along them; plants are segmented from soil, mulch and weeds.
  About 20 training frames from rows 0, 1, 3 and 7 test frames from row 2 (4.3.1: 20 / 7, no
  plant in both). Fig. 4.6(a): accuracy against N with and without CRF.
tags: [segmentation, paper-fig-4.6, slow]
seed: 1
config:
  world: {stage: young, rows: 4, plants_per_row: 8}
  train_rows: [0, 1, 3]
  test_rows: [2]
  frames_per_row: 7
  stride: 14
  targets: [plant]
