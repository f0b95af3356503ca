name: rotated-40
description: "20.6 deg roof rotated 40 deg from the paper's: downhill heading 130 deg (south-east)"
roof:
  present: true
  incline_deg: 20.6
  heading_deg: 130.0
  center_ned_m: [2.0, 0.0, -0.8]
  size_m: [2.0, 2.0]
  thickness_m: 0.1
  friction: 1.0
seed: 40
