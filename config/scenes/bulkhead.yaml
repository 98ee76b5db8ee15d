format: thermocell-scene-v1
name: bulkhead-segment
comment: >
  The bulkhead segment of plans/bulkhead.yaml: a doubly curved part, 700 mm across
  a sphere of 3 m radius (a pressure bulkhead's dome near its apex), with seven
  planted defects of the same kinds, sizes and depths as the demo panel's (air
  0.05 mm, PTFE 0.1 mm, aluminium foil 0.02 mm): D1-D6 within the depth the plan
  can show for their kind, D7 at 3.6 mm beyond 2 mu of the lowest frequency. The
  centres lie on the sphere. The error sources of a real cell are on at the seed
  thesis' sizes, as in scenes/demo.yaml.
seed: 20261218
part:
  surface: {kind: dome_sector, radius_mm: 3000, length_mm: 700, vertex_spacing_mm: 2}
material:
  name: CFRP
  diffusivity_mm2_s: 0.4
  conductivity_w_mk: 0.6
  thickness_mm: 4
  emissivity: 0.92
  in_plane_anisotropy: 4
  fibre_direction: [1, 0, 0]
defects:
  - {id: D1, shape: circle, size_mm: 20, center_mm: [-200.000, -120.000, -9.080], depth_mm: 0.3, kind: air_gap}
  - {id: D2, shape: square, size_mm: 15, center_mm: [-60.000, 150.000, -4.353], depth_mm: 0.6, kind: ptfe_film}
  - {id: D3, shape: circle, size_mm: 12, center_mm: [90.000, -30.000, -1.500], depth_mm: 1.0, kind: air_gap}
  - {id: D4, shape: circle, size_mm: 25, center_mm: [230.000, 120.000, -11.238], depth_mm: 1.5, kind: air_gap}
  - {id: D5, shape: square, size_mm: 20, center_mm: [40.000, -250.000, -10.702], depth_mm: 2.0, kind: ptfe_film}
  - {id: D6, shape: circle, size_mm: 10, center_mm: [-250.000, 130.000, -13.263], depth_mm: 0.5, kind: aluminium_foil}
  - {id: D7, shape: circle, size_mm: 20, center_mm: [150.000, 200.000, -10.435], depth_mm: 3.6, kind: air_gap}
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
