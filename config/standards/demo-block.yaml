format: thermocell-standard-v1
id: TC-RS-0001
issuer: thermocell reference laboratory (demo)
date: 2026-12-01
expiry: 2027-11-30
comment: >
  The demo cell's reference block: a flat CFRP plate of the demo panel's laminate with
  six certified inserts, each wider than its band's a90/95 in the demo plan's POD study
  (config/pod/demo), so that a cell in order finds them all. Centres on the surface, in
  the block's coordinates (the plate spans x +-200, y +-150 at z = 0).
part:
  surface: {kind: flat_plate, length_mm: 400, width_mm: 300, vertex_spacing_mm: 2}
material:
  name: CFRP
  diffusivity_mm2_s: 0.4
  conductivity_w_mk: 0.6
  thickness_mm: 4
  emissivity: 0.92
  in_plane_anisotropy: 4
  fibre_direction: [1, 0, 0]
inserts:
  - {id: RS1, kind: air_gap, shape: circle, size_mm: 6, depth_mm: 0.5, center_mm: [-100, -60, 0]}
  - {id: RS2, kind: air_gap, shape: circle, size_mm: 6, depth_mm: 1.0, center_mm: [0, -60, 0]}
  - {id: RS3, kind: air_gap, shape: circle, size_mm: 6, depth_mm: 1.5, center_mm: [100, -60, 0]}
  - {id: RS4, kind: ptfe_film, shape: circle, size_mm: 10, depth_mm: 0.5, center_mm: [-100, 60, 0]}
  - {id: RS5, kind: ptfe_film, shape: circle, size_mm: 10, depth_mm: 1.0, center_mm: [0, 60, 0]}
  - {id: RS6, kind: release_film, shape: circle, size_mm: 12, depth_mm: 1.2, center_mm: [100, 60, 0]}
tolerances: {position_mm: 2, depth_mm: 0.3, depth_pct: 25}
