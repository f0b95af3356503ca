# The paper's protocol (as paper.yaml: 11.3 / 20.6 / 30.5 deg x 3 seeds, roof downhill east, aligned with
# the nose) on the "typical hardware" profile (sim/scenarios/hardware.yaml; every value and its source in
# docs/sim-fidelity.md). `uamflight campaign sim/scenarios/paper-hardware.yaml --jobs 2`.
# Each run's seed also draws its own joint zero offsets (hardware.joint_zero_offset_deg_std), as each
# power-up of the real arms homes them anew. The lab mock-up roof is flat (roof.profile stays flat).
name: paper-hardware
description: "paper protocol on the typical-hardware profile: 11.3 / 20.6 / 30.5 deg, 3 runs each"
seed: 2025
sets:
  - name: "11.3"
    base: paper-11.3
    runs: 3
    seed: 1100
    set: &hardware
      noise.mocap_position_m: 0.001
      hardware.joint_zero_offset_deg_std: 1.0
      hardware.servo_backlash_deg: 1.0
      hardware.servo_compliance_deg_per_nm: 2.0
      hardware.ext_stage_backlash_deg: 0.5
      hardware.ext_stage_compliance_deg_per_nm: 0.5
      hardware.link_flex_m_per_n: 0.0002
      hardware.joint_state_latency_s: 0.04
      hardware.servo_current_noise_a: 0.0
      hardware.servo_current_lsb_a: 0.0065
      hardware.mocap_latency_s: 0.015
      hardware.mocap_misalignment_deg: [1.0, 1.0, 1.0]
      hardware.level_bias_deg: [0.5, 0.5]
    random: &mismatch
      mismatch.thrust_scale: {uniform: [0.95, 1.05]}
      mismatch.inertia_scale: {uniform: [0.90, 1.10]}
  - name: "20.6"
    base: paper-20.6
    runs: 3
    seed: 2000
    set: *hardware
    random: *mismatch
  - name: "30.5"
    base: paper-30.5
    runs: 3
    seed: 3000
    set: *hardware
    random: *mismatch
