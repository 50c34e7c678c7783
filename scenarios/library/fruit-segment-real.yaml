name: fruit-segment-real
runner: fruit_segment_real
description: >
  Chapter 4's dense segmentation (superpixels, dense SIFT, visual words, SVM, CRF), the same with
  our additions for real images (own histogram, colour words, non-fruit samples near fruit) and
  Fig. 4.1's colour baseline on real labelled images, k-fold by file name (default: the shared
  conveyor pineapples, 3 folds; ACFR apples, 3 folds; MangoNet day trees, 2 folds), downscaled to
  720 px; Table 4.1's pixel accuracy, hits, misses and false alarms per set, which images trained
  and which scored, and apart the pineapples never used to choose the additions.
tags: [segmentation, real-data, paper-table-4.1, slow]
seed: 1
# nothing is tuned on a seed: the folds are fixed by file name, the seed draws the dictionary's
# descriptors and the SVM's samples.
tuning_seeds: []
config: {}
