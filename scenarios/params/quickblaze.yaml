# QuickBlaze parameters: Table 2.1's values (not yet calibrated on fire-calibration).
motion: {flame_initial_threshold: 40.0, smoke_threshold: 40.0, alpha: 0.02}
flame_color: {red_threshold: 230, saturation_threshold: 0.7, intensity_threshold: 150}
smoke_color: {channel_difference: 10}
flow: {growth_threshold: 10.0, frames: 8}
turbulence: {max_color_change: 60, omega_threshold: 2.0, window_frames: 3, min_area_px: 100.0}
