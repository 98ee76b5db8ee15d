format: thermocell-plan-v1
name: p
part:
  surface: {kind: flat_plate, length_mm: 100, width_mm: 50, vertex_spacing_mm: 5}
material: {name: CFRP, diffusivity_mm2_s: 0.4}
robot: {base: 1, tool: 0}
pose_method: robot
excitation: {offset_pct: 50, amplitude_pct: 40}
lockin:
  - {frequency_hz: 0.4, transient_periods: 1, measurement_periods: 2, frame_rate_hz: 8}
fields:
  - {id: 1, base_from_cam: [0, 0, 550, 0, 0, 180]}
