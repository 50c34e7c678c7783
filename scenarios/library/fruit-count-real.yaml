name: fruit-count-real
runner: fruit_count_real
description: >
  Chapter 5's counting methods A-D on real labelled images (default: the shared ACFR apples,
  2 folds; ACFR mangoes, 3 folds; the MangoYOLO night tile, scored only), k-fold by file name.
  Models trained three ways for each fold: on the synthetic calibration canopies only (the
  defaults), on the other folds' real labels, and on both; Table 5.4's statistics and the mean
  absolute count error per image side by side, with the simulated figure of the same models.
tags: [counting, real-data, sim-to-real, slow]
seed: 1
# nothing is tuned on a seed: the folds are fixed by file name, the seed only draws the pixel
# samples and the segmenter's dictionary.
tuning_seeds: []
config: {}
