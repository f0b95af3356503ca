name: paper-20.6
description: "20.6 deg roof, downhill east, friction 1.0"
roof:
  present: true
  incline_deg: 20.6
  heading_deg: 90.0
  center_ned_m: [2.0, 0.0, -0.8]
  size_m: [2.0, 2.0]
  thickness_m: 0.1
  friction: 1.0
seed: 20
