format: thermocell-camera-v1
comment: >
  MWIR camera with 20 x 16 deg optic, calibrated at 550 mm working distance
  (seed thesis; ARCHITECTURE.md "Reference values").
width_px: 640
height_px: 512
fx: 1972.26
fy: 1967.29
cx: 311.07
cy: 250.61
skew: 0
distortion: {k1: -0.25504, k2: -3.90877, p1: 0.00015, p2: -0.00021, k3: 0}
reprojection_error_px: 0.076
