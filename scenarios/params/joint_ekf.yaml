# joint and sensor_correction: fitted by pursuit-ekf-fit on box-sensor seeds [1001, 1002, 1003, 1004], noise levels [0.05, 0.15, 0.3, 0.1]; reset_sigma 1.5 after the fit.
# joint_tracker and sensor_correction_tracker (boxes from a visual tracker): benchmarks/tune_joint_ekf.py --refit sanity+decay1+gate0.9999/3 --scales 0.3,1,3,10,30: the additions chosen and both filters' target noise scaled on rendered training flights, seeds [300, 301] of every rendered pursuit scenario.
joint:
  box_noise_lambda: 0.1
  eta: 0.030890128867570112
  rho:
  - 1.5590662655384
  - 6.555618389765473
  - 0.006222008423103629
  - 0.0010851004533399987
  - 0.5094370949504783
  - 0.570711010372862
  - 0.09368806958103194
  - 0.00751947679060668
  reset_sigma: 1.5
sensor_correction:
  box_noise_lambda: 0.1
  eta: 0.0014410565825101237
  rho:
  - 5.652109874169354
  - 1.0153385516072175
  - 1.29312411404891
  - 0.00021359559421147315
  - 0.5
  - 0.5
  - 0.1
  - 0.05
  reset_sigma: 1.5
joint_tracker:
  box_noise_lambda: 0.1
  eta: 0.9267038660271034
  rho:
  - 4.6771987966152
  - 19.66685516929642
  - 0.18666025269310887
  - 0.03255301360019996
  - 0.5094370949504783
  - 0.570711010372862
  - 0.09368806958103194
  - 0.00751947679060668
  reset_sigma: 1.5
  gate_probability: 0.9999
  gate_max_rejections: 3
  box_sanity: true
  velocity_decay_s: 1.0
sensor_correction_tracker:
  box_noise_lambda: 0.1
  eta: 0.0004323169747530371
  rho:
  - 5.652109874169354
  - 1.0153385516072175
  - 0.387937234214673
  - 6.407867826344194e-05
  - 0.5
  - 0.5
  - 0.1
  - 0.05
  reset_sigma: 1.5
