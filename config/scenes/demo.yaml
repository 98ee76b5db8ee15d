format: thermocell-scene-v1
name: demo-panel
comment: >
  The demo panel of plans/demo.yaml with eight planted defects, as thin layers
  (air 0.05 mm, PTFE 0.1 mm, aluminium foil 0.02 mm). D1-D5 lie within the depth
  the plan can show for their kind; D6, a foil at 0.5 mm, lies beyond its kind's
  (0.30 mm: a foil's contact resistances show little); D7 at 3.6 mm lies beyond 2 mu of the lowest
  frequency (3.19 mm at 0.05 Hz) and must not be found. D8, 5 mm across at
  1.2 mm, is narrow: the heat flowing past its edge takes a third of its 1D
  contrast; it must be found, and its depth needs that heat flow (the 1D model
  alone reads it 0.5 mm too deep). The error sources of a
  real cell are on at the seed thesis' sizes: the part off its CAD mesh, the
  projector's pose error and jitter, laser spots heated by their power, the
  camera's fixed pattern and drift, the lamps' pattern and drift, the robot's
  warm-up.
seed: 20261213
part:
  surface: {kind: cylinder_sector, radius_mm: 2000, length_mm: 1000, width_mm: 500, vertex_spacing_mm: 2}
material:
  name: CFRP
  diffusivity_mm2_s: 0.4
  conductivity_w_mk: 0.6
  thickness_mm: 4
  emissivity: 0.92
  in_plane_anisotropy: 4
  fibre_direction: [1, 0, 0]
defects:
  - {id: D1, shape: circle, size_mm: 20, center_mm: [-298.876, -120.000, -22.458], depth_mm: 0.3, kind: air_gap}
  - {id: D2, shape: square, size_mm: 15, center_mm: [-119.928, 60.000, -3.599], depth_mm: 0.6, kind: ptfe_film}
  - {id: D3, shape: circle, size_mm: 12, center_mm: [39.997, -40.000, -0.400], depth_mm: 1.0, kind: air_gap}
  - {id: D4, shape: circle, size_mm: 25, center_mm: [209.614, 150.000, -11.015], depth_mm: 1.5, kind: air_gap}
  - {id: D5, shape: square, size_mm: 20, center_mm: [377.718, -160.000, -35.992], depth_mm: 2.0, kind: ptfe_film}
  - {id: D6, shape: circle, size_mm: 10, center_mm: [-416.920, 170.000, -43.938], depth_mm: 0.5, kind: aluminium_foil}
  - {id: D7, shape: circle, size_mm: 20, center_mm: [119.928, -180.000, -3.599], depth_mm: 3.6, kind: air_gap}
  - {id: D8, shape: circle, size_mm: 5, center_mm: [300.000, 60.000, -22.628], depth_mm: 1.2, kind: air_gap}
robot_error:
  position_error_min_mm: 0.5
  position_error_max_mm: 2.6
  orientation_error_deg: 0.05
  thermal_drift_mm_per_h: 0.25
  warm_up_drift_mm: 1.25
  warm_up_minutes: 20
part_deviation:
  amplitude_mm: 0.5
  length_mm: 300
projector:
  alignment_residual_mm: 0.2
  pose_error: true
  pointing_jitter_mm: 0.05
  laser_power_mw: 3
  beam_diameter_mm: 1.0
camera:
  intrinsics: ../calibration/thesis-camera.yaml
  # The true flange_from_cam differs from the calibrated one by this much.
  calibration_error: [0.3, -0.2, 0.4, 0.02, -0.01, 0.015]
  netd_mk: 22
  bits: 14
  counts_per_kelvin: 100
  ambient_k: 295.15
  fpn_offset_mk: 30
  fpn_gain_pct: 1
  bad_pixels: 40
  nuc_drift_mk_per_h: 50
lamps:
  irradiance_w_m2: 1500
  time_constant_s: 0.3
  pattern_nonuniformity_pct: 5
  drift_pct_per_h: -1
