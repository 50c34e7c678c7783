name: field-mature-seeds
description: >
  Table 4.1's fruit rows (field-mature-rows, crown not part of the fruit) on eight simulated
  fields, seeds 1-8: how pixel accuracy, hits and false alarms of the proposed method and the
  sparse-keypoint baseline vary with the field, and the detection rates pooled over all fields'
  fruit (Table 4.1's methods, the proposed method's and the sparse keypoints' hits apart for
  fruit wholly inside the frame and fruit cut by its edge, and Fig. 4.6's N with the CRF).
  About 2.5 min per seed alone on 2 cores; a run holds about 2 GB, so --workers 2 fits (about
  12 min).
scenarios: [field-mature-rows]
seeds: {start: 1, count: 8}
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
totals:
  - {numerator: targets.fruit.table_4_1.proposed.hits,
     denominator: targets.fruit.table_4_1.proposed.fruits, label: "hits, proposed (N = 2, CRF)"}
  - {numerator: targets.fruit.table_4_1.sparse_keypoints.hits,
     denominator: targets.fruit.table_4_1.sparse_keypoints.fruits, label: "hits, sparse keypoints"}
  - {numerator: targets.fruit.table_4_1.proposed.interior_hits,
     denominator: targets.fruit.table_4_1.proposed.interior_fruits,
     label: "hits inside the frame, proposed (N = 2, CRF)"}
  - {numerator: targets.fruit.table_4_1.proposed.edge_hits,
     denominator: targets.fruit.table_4_1.proposed.edge_fruits,
     label: "hits cut by the frame edge, proposed (N = 2, CRF)"}
  - {numerator: targets.fruit.table_4_1.sparse_keypoints.interior_hits,
     denominator: targets.fruit.table_4_1.sparse_keypoints.interior_fruits,
     label: "hits inside the frame, sparse keypoints"}
  - {numerator: targets.fruit.table_4_1.colour.hits,
     denominator: targets.fruit.table_4_1.colour.fruits, label: "hits, colour"}
  - {numerator: targets.fruit.fig_4_6.0.svm_crf.hits,
     denominator: targets.fruit.fig_4_6.0.svm_crf.fruits, label: "hits, N = 0 with CRF"}
  - {numerator: targets.fruit.fig_4_6.1.svm_crf.hits,
     denominator: targets.fruit.fig_4_6.1.svm_crf.fruits, label: "hits, N = 1 with CRF"}
  - {numerator: targets.fruit.fig_4_6.3.svm_crf.hits,
     denominator: targets.fruit.fig_4_6.3.svm_crf.fruits, label: "hits, N = 3 with CRF"}
