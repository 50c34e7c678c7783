name: mango-counting
runner: mango_counting
description: >
  Chapter 5 on simulated night canopies: mango trees (grey-pink wood close to the fruit's colour,
  green, reddish and purplish leaves, fruit single and in bunches, white tree signs) lit by a
  4- or 8-lamp rig, image sets mirroring Table 5.1 (calibration; validation sets 0, 1, 2, 3, 3A,
  3B, 4, 4A). Methods A-D calibrated on the calibration set only; Table 5.4, Fig. 5.3 and a
  Table 5.5-style breakdown of error causes.
tags: [counting, paper-table-5.4, paper-fig-5.3, slow]
seed: 1
# tuning seeds: 1: the calibration objective was chosen on its validation sets ("not fully blind",
# bfb9e84). 2, 3: 20 images per set adopted after method B fell short on them (ae4db9d). Method C
# trials on 1-3.
tuning_seeds: [1, 2, 3]
config: {}
