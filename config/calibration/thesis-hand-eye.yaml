format: thermocell-hand-eye-v1
comment: Flange to camera from the seed thesis' hand-eye calibration at 550 mm.
flange_from_cam: [17.711, 38.240, 705.076, 150.584, -0.236, -35.485]
standoff_mm: 550
