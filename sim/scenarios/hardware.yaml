# "Typical hardware": the real vehicle's error sources at the typical values of docs/sim-fidelity.md (each
# with its source and cited range there), on the default 20.6 deg roof. A profile to fly (`--scenario
# hardware`) and the base that paper-hardware.yaml and randomized-hardware.yaml copy the `hardware:` block of.
# The lab mock-up roof is taken as flat (no source documents its surface): roof.profile stays flat.
name: hardware
description: "typical hardware errors (docs/sim-fidelity.md) on the default 20.6 deg roof"
roof: {incline_deg: 20.6, heading_deg: 90.0}
hardware: &typical
  joint_zero_offset_deg_std: 1.0        # power-up homing; ASSUMPTION within 0.3-3
  servo_backlash_deg: 1.0               # STS3215 measured 0.62-1.30, spec <= 0.5 per side
  servo_compliance_deg_per_nm: 2.0      # SO-ARM100 #134 1.7-2.5, backlash paper ~2.3
  ext_stage_backlash_deg: 0.5           # belt 0.1 .. printed gears 1.0 (range 0-2); ASSUMPTION
  ext_stage_compliance_deg_per_nm: 0.5  # GT2 belt stage, computed 0.1-1.8
  link_flex_m_per_n: 0.0002             # CF tube at 0.33 m: 0.1-0.3 mm/N (beam computation)
  joint_state_latency_s: 0.04           # 25 Hz publishing (authors' driver), range 0.02-0.06
  servo_current_noise_a: 0.0            # no source: noise.current_a (0.01 A) stays the only noise
  servo_current_lsb_a: 0.0065           # Present_Current register: 6.5 mA per count
  mocap_latency_s: 0.015                # OptiTrack/Qualisys 4-7 ms + ROS 2/Wi-Fi legs; range 0.005-0.05
  mocap_misalignment_deg: [1.0, 1.0, 1.0]  # manual rigid-body alignment; ASSUMPTION within 0.2-3
  level_bias_deg: [0.5, 0.5]            # level residual after calibration; ASSUMPTION within 0.2-2
