name: flat
description: "a level platform 0.8 m above the ground"
roof:
  present: true
  incline_deg: 0.0
  heading_deg: 90.0
  center_ned_m: [2.0, 0.0, -0.8]
  size_m: [2.0, 2.0]
  thickness_m: 0.1
  friction: 1.0
seed: 1
