name: fire-calibrate-real
runner: fire_calibrate_joint
description: >
  Calibrates QuickBlaze and its false-alarm suppression on labelled real clips (default: the
  shared clips of ../shared/data/fire with scenarios/labels/fire_shared.csv) and the synthetic
  calibration and hard sets together; leave-one-clip-out figures per real clip, sim and real
  side by side, and the rank correlation of synthetic and real frame error rates over the grid.
  Writes quickblaze.yaml.
tags: [fire, calibration, real-data, slow]
seed: 1
# tuning seeds: the synthetic sets of this run are generated at its seed, and the parameters
# chosen at seed 1 are the frozen scenarios/params/quickblaze.yaml.
tuning_seeds: [1]
config: {}
