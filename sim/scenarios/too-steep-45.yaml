name: too-steep-45
description: "45 deg roof: above the landing planner's maximum; the mission must refuse to land"
roof:
  present: true
  incline_deg: 45.0
  heading_deg: 90.0
  center_ned_m: [2.0, 0.0, -0.8]
  size_m: [2.0, 2.0]
  thickness_m: 0.1
  friction: 1.0
seed: 45
