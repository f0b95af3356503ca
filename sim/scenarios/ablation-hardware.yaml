# Ablation of the hardware error sources on the paper protocol (issue #16): which source matters for
# which method. One set per source at its "typical hardware" value (sim/scenarios/hardware.yaml, cited in
# docs/sim-fidelity.md), one with none ("ideal") and one with all of them ("all"). Every set flies the
# same 9 runs: the three paper roofs x 3 noise seeds, the same model mismatch per run, so a set differs
# from "ideal" only by its source (paired runs).
#   uamflight campaign sim/scenarios/ablation-hardware.yaml --jobs 2
#   uamflight campaign sim/scenarios/ablation-hardware.yaml --jobs 2 --mission config/seed-baseline.yaml
name: ablation-hardware
description: "paper protocol x each hardware error source alone, none and all (9 paired runs per set)"
seed: 2025
sets:
  - name: "ideal"
    description: "no hardware error"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: &runs
      # 11.3 / 20.6 / 30.5 deg x 3; thrust and inertia mismatch fixed per run inside paper.yaml's ranges.
      - {roof.incline_deg: 11.3, mismatch.thrust_scale: 0.97, mismatch.inertia_scale: 1.06}
      - {roof.incline_deg: 11.3, mismatch.thrust_scale: 1.02, mismatch.inertia_scale: 0.93}
      - {roof.incline_deg: 11.3, mismatch.thrust_scale: 1.04, mismatch.inertia_scale: 1.01}
      - {roof.incline_deg: 20.6, mismatch.thrust_scale: 0.96, mismatch.inertia_scale: 0.97}
      - {roof.incline_deg: 20.6, mismatch.thrust_scale: 1.01, mismatch.inertia_scale: 1.08}
      - {roof.incline_deg: 20.6, mismatch.thrust_scale: 1.03, mismatch.inertia_scale: 0.92}
      - {roof.incline_deg: 30.5, mismatch.thrust_scale: 0.98, mismatch.inertia_scale: 1.03}
      - {roof.incline_deg: 30.5, mismatch.thrust_scale: 1.05, mismatch.inertia_scale: 0.95}
      - {roof.incline_deg: 30.5, mismatch.thrust_scale: 0.95, mismatch.inertia_scale: 1.09}
    set:
      noise.mocap_position_m: 0.001
  - name: "zero-offset"
    description: "joint_zero_offset_deg_std alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.joint_zero_offset_deg_std: 1.0
  - name: "servo-backlash"
    description: "servo_backlash_deg alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.servo_backlash_deg: 1.0
  - name: "servo-compliance"
    description: "servo_compliance_deg_per_nm alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.servo_compliance_deg_per_nm: 2.0
  - name: "stage-backlash"
    description: "ext_stage_backlash_deg alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.ext_stage_backlash_deg: 0.5
  - name: "stage-compliance"
    description: "ext_stage_compliance_deg_per_nm alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.ext_stage_compliance_deg_per_nm: 0.5
  - name: "link-flex"
    description: "link_flex_m_per_n alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.link_flex_m_per_n: 0.0002
  - name: "joint-latency"
    description: "joint_state_latency_s alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.joint_state_latency_s: 0.04
  - name: "current-lsb"
    description: "servo_current_lsb_a alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.servo_current_lsb_a: 0.0065
  - name: "mocap-latency"
    description: "mocap_latency_s alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.mocap_latency_s: 0.015
  - name: "mocap-misalign"
    description: "mocap_misalignment_deg alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.mocap_misalignment_deg: [1.0, 1.0, 1.0]
  - name: "level-bias"
    description: "level_bias_deg alone"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.level_bias_deg: [0.5, 0.5]
  - name: "all"
    description: "every source at its typical value (hardware.yaml)"
    base: paper-20.6
    seed: 7000
    runs: 1
    variations: *runs
    set:
      noise.mocap_position_m: 0.001
      hardware.joint_zero_offset_deg_std: 1.0
      hardware.servo_backlash_deg: 1.0
      hardware.servo_compliance_deg_per_nm: 2.0
      hardware.ext_stage_backlash_deg: 0.5
      hardware.ext_stage_compliance_deg_per_nm: 0.5
      hardware.link_flex_m_per_n: 0.0002
      hardware.joint_state_latency_s: 0.04
      hardware.servo_current_lsb_a: 0.0065
      hardware.mocap_latency_s: 0.015
      hardware.mocap_misalignment_deg: [1.0, 1.0, 1.0]
      hardware.level_bias_deg: [0.5, 0.5]
      hardware.servo_current_noise_a: 0.0
