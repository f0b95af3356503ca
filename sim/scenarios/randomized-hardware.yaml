# randomized.yaml (0-35 deg, any heading, mismatch, probe-start jitter, two gusts, mode_3d on) on the hardware
# profile, each knob drawn per run within its cited range (docs/sim-fidelity.md, section "Ranges"), and the
# roof's surface drawn among the four kinds at their typical depth and wavelength.
# `uamflight campaign sim/scenarios/randomized-hardware.yaml --jobs 2` (100 runs).
# Signed knobs (misalignment, level bias) are drawn in -max..max: magnitudes below the cited minimum are
# drawn too (better than the real vehicle, never worse than the cited maximum).
name: randomized-hardware
description: "100 runs: randomized.yaml with every hardware knob drawn in its cited range, and roof profiles"
seed: 6161
sets:
  - name: random
    base:
      name: paper-20.6
      roof: {present: true, incline_deg: 20.6, heading_deg: 90.0, center_ned_m: [2.0, 0.0, -0.8],
             size_m: [2.0, 2.0], thickness_m: 0.1, friction: 1.0}
      seed: 20
      hardware: {servo_current_lsb_a: 0.0065}
      faults:
        gusts:
          - {at_s: 50.0, force_ned_n: [0.0, 0.0, 0.0], duration_s: 1.0}
          - {at_s: 90.0, force_ned_n: [0.0, 0.0, 0.0], duration_s: 1.0}
    mode_3d: "on"
    runs: 100
    seed: 61000
    set:
      noise.mocap_position_m: 0.001
    random:
      roof.incline_deg: {uniform: [0.0, 35.0]}
      roof.heading_deg: {uniform: [0.0, 360.0]}
      roof.profile.kind: {choice: [flat, corrugated, trapezoidal, shingle]}
      mismatch.thrust_scale: {uniform: [0.95, 1.05]}
      mismatch.inertia_scale: {uniform: [0.90, 1.10]}
      probe_offset_ned_m.0: {uniform: [-0.15, 0.15]}
      probe_offset_ned_m.1: {uniform: [-0.15, 0.15]}
      probe_offset_ned_m.2: {uniform: [-0.10, 0.10]}
      faults.gusts.0.at_s: {uniform: [30.0, 70.0]}
      faults.gusts.0.duration_s: {uniform: [0.5, 2.0]}
      faults.gusts.0.force_ned_n.0: {uniform: [-3.0, 3.0]}
      faults.gusts.0.force_ned_n.1: {uniform: [-3.0, 3.0]}
      faults.gusts.1.at_s: {uniform: [70.0, 110.0]}
      faults.gusts.1.duration_s: {uniform: [0.5, 2.0]}
      faults.gusts.1.force_ned_n.0: {uniform: [-3.0, 3.0]}
      faults.gusts.1.force_ned_n.1: {uniform: [-3.0, 3.0]}
      hardware.joint_zero_offset_deg_std: {uniform: [0.3, 3.0]}
      hardware.servo_backlash_deg: {uniform: [0.5, 2.0]}
      hardware.servo_compliance_deg_per_nm: {uniform: [1.5, 2.5]}
      hardware.ext_stage_backlash_deg: {uniform: [0.0, 2.0]}
      hardware.ext_stage_compliance_deg_per_nm: {uniform: [0.1, 1.8]}
      hardware.link_flex_m_per_n: {uniform: [0.0001, 0.0003]}
      hardware.joint_state_latency_s: {uniform: [0.02, 0.06]}
      hardware.mocap_latency_s: {uniform: [0.005, 0.05]}
      hardware.mocap_misalignment_deg.0: {uniform: [-3.0, 3.0]}
      hardware.mocap_misalignment_deg.1: {uniform: [-3.0, 3.0]}
      hardware.mocap_misalignment_deg.2: {uniform: [-3.0, 3.0]}
      hardware.level_bias_deg.0: {uniform: [-2.0, 2.0]}
      hardware.level_bias_deg.1: {uniform: [-2.0, 2.0]}
