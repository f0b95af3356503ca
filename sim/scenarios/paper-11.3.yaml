# The paper's shallowest roof (Brummelhuis et al., 11.3 deg): slope falls toward east (heading 90 deg),
# as in the flights (estimated headings within ~6 deg of 90/270 deg).
name: paper-11.3
description: "11.3 deg roof, downhill east, friction 1.0"
roof:
  present: true
  incline_deg: 11.3
  heading_deg: 90.0
  center_ned_m: [2.0, 0.0, -0.8]   # top-surface centre, NED [m]: 0.8 m above the ground
  size_m: [2.0, 2.0]               # along-slope, across [m]
  thickness_m: 0.1
  friction: 1.0
start:
  position_ned_m: [0.0, 0.0]
  yaw_deg: 0.0
seed: 11
