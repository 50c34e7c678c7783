# fitted by pursuit-ekf-fit on seeds [1001, 1002, 1003, 1004], noise levels [0.05, 0.15, 0.3, 0.1]
# reset_sigma set to 1.5 after the fit (no training flight triggers a reset at either value;
# 1.5 lets the rendered flights recover from partial-occlusion boxes).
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
