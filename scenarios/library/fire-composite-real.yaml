name: fire-composite-real
runner: fire_composite
description: >
  Synthetic flames and smoke composited over the labelled real distractor clips (default: the
  shared ones): real backgrounds, traffic, lights and cameras, exact truth and an onset drawn
  with the seed. Fire found, delay and the false frames before each onset, per clip.
tags: [fire, real-data, slow]
seed: 11
config: {}
