name: field-mature-seeds
description: >
  Table 4.1's fruit rows (field-mature-rows, crown not part of the fruit) on four simulated
  fields, seeds 1-4: how pixel accuracy, hits and false alarms of the proposed method and the
  sparse-keypoint baseline vary with the field. About 2.5 min per seed alone on 2 cores; a run
  holds about 2 GB, so --workers 2 fits.
scenarios: [field-mature-rows]
seeds: {start: 1, count: 4}
set: {targets: [fruit]}
report:
  - x: seed
    metrics: [targets.fruit.table_4_1.proposed.hit_rate,
              targets.fruit.table_4_1.sparse_keypoints.hit_rate]
    labels: ["proposed (N = 2, CRF)", "sparse keypoints"]
    ylabel: hits [fraction of fruits]
    title: Table 4.1 hits per seed
  - x: seed
    metrics: [targets.fruit.table_4_1.proposed.false_alarm_rate,
              targets.fruit.table_4_1.sparse_keypoints.false_alarm_rate]
    labels: ["proposed (N = 2, CRF)", "sparse keypoints"]
    ylabel: false alarms [fraction of the frame]
    title: Table 4.1 false alarms per seed
