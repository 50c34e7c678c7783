# QuickBlaze parameters calibrated by fire-calibrate on the calibration set only
# (testbed run fire-calibrate, seed 1: both streams detect both calibration fires with no
# balloon alarm; mean delay 17.0 frames flame stream, 34.0 frames smoke stream)
color_balance: false
motion:
  flame_initial_threshold: 40.0
  smoke_threshold: 6.0
  alpha: 0.02
flame_color:
  red_threshold: 200
  saturation_threshold: 0.7
  intensity_threshold: 120
smoke_color:
  channel_difference: 15
flame_morphology:
  close_size: 5
  open_size: 3
  min_perimeter_px: 16.0
smoke_morphology:
  size: 3
  min_perimeter_px: 16.0
growth:
  frames: 8
  repeat_windows: true
flow:
  growth_threshold: 0.0
  frames: 8
  max_corners: 50
  quality: 0.01
  min_distance_px: 2.0
turbulence:
  max_color_change: 60
  omega_threshold: 0.25
  window_frames: 3
  min_area_px: 100.0
