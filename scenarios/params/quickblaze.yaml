# QuickBlaze parameters chosen by `testbed run fire-calibrate-real --seed 1` (2026-12-23) on the
# 27 labelled real clips of ../shared/data/fire (scenarios/labels/fire_shared.csv, at most 300
# usable frames each) and the synthetic calibration and hard sets at seed 1, by the rule of
# scenarios/runners/fire_calibrate_joint.py (every synthetic fire found, then the fewest missed
# real fire clips + mean distractor FER / 5 points). Smoke dynamics and alarm persistence (3 of
# 5 frames) are on. In-sample: 7 of 10 real fire clips found, 16.8 % of the real distractor
# frames flagged; leave-one-clip-out: 4 of 10, 19.1 % (the parameters before, chosen on
# synthetic videos alone: 8 of 10, 46.8 %). Issue 22's goals (<= 1 %) are not met.
color_balance: false
motion:
  flame_initial_threshold: 40.0
  smoke_threshold: 6.0
  alpha: 0.02
  flame_min_threshold: 0.0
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
suppression:
  persistence:
    enabled: true
    frames: 3
    window: 5
    cell_px: 16
  smoke_dynamics:
    enabled: true
    window_frames: 8
    min_growth: 0.15
    min_rise_px: 2.0
    max_edge_ratio: 1.0
    texture_min: 4.0
    textured_fraction: 0.1
    background_rate: 0.05
  global_change:
    enabled: false
    pixel_change: 15.0
    max_changed_fraction: 0.25
    max_mean_shift: 6.0
    hold_frames: 5
    max_camera_shift_px: 0.5
    camera_grid_px: 12
    camera_min_textured: 0.25
