# Free parameters of the joint EKF and of the sensor-correction baseline (Eqs. 3.20-3.22).
# Placeholder values; replaced by `testbed run pursuit-ekf-fit` (fitted on training seeds).
joint:
  box_noise_lambda: 0.1
  eta: 1.0
  rho: [1.0, 4.0, 1.0, 20.0, 0.5, 0.5, 0.1, 0.05]
  reset_sigma: 3.0
sensor_correction:
  box_noise_lambda: 0.1
  eta: 1.0
  rho: [1.0, 4.0, 1.0, 20.0, 0.5, 0.5, 0.1, 0.05]
  reset_sigma: 3.0
