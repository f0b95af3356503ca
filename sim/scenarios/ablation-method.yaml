# Ablation of the method (issue #17) on the typical-hardware profile: which part buys how much. Every set
# flies the same 18 paired runs: the paper's three roofs (11.3 / 20.6 / 30.5 deg, downhill east, aligned
# with the nose) x 3 model mismatches, once flat (the lab mock-up) and once a trapezoidal sheet (35 mm at
# 200 mm, the hardest profile), so a set differs from "ours" only by its `mission:` changes.
#   uamflight campaign sim/scenarios/ablation-method.yaml --jobs 2
# (the seed baseline on the same runs: add --mission config/seed-baseline.yaml)
name: ablation-method
description: "the method's parts on paper roofs x {flat, trapezoidal}, typical hardware (18 paired runs per set)"
seed: 2026
sets:
  - name: ours
    description: "config/mission.yaml: 3 contacts, refined to the interval (up to 6), outliers left out, pad level"
    base: paper-20.6
    seed: 8000
    runs: 1
    variations: &runs
      - {roof.incline_deg: 11.3, roof.profile.kind: flat, mismatch.thrust_scale: 0.97, mismatch.inertia_scale: 1.06}
      - {roof.incline_deg: 11.3, roof.profile.kind: flat, mismatch.thrust_scale: 1.02, mismatch.inertia_scale: 0.93}
      - {roof.incline_deg: 11.3, roof.profile.kind: flat, mismatch.thrust_scale: 1.04, mismatch.inertia_scale: 1.01}
      - {roof.incline_deg: 20.6, roof.profile.kind: flat, mismatch.thrust_scale: 0.96, mismatch.inertia_scale: 0.97}
      - {roof.incline_deg: 20.6, roof.profile.kind: flat, mismatch.thrust_scale: 1.01, mismatch.inertia_scale: 1.08}
      - {roof.incline_deg: 20.6, roof.profile.kind: flat, mismatch.thrust_scale: 1.03, mismatch.inertia_scale: 0.92}
      - {roof.incline_deg: 30.5, roof.profile.kind: flat, mismatch.thrust_scale: 0.98, mismatch.inertia_scale: 1.03}
      - {roof.incline_deg: 30.5, roof.profile.kind: flat, mismatch.thrust_scale: 1.05, mismatch.inertia_scale: 0.95}
      - {roof.incline_deg: 30.5, roof.profile.kind: flat, mismatch.thrust_scale: 0.95, mismatch.inertia_scale: 1.09}
      - {roof.incline_deg: 11.3, roof.profile.kind: trapezoidal, mismatch.thrust_scale: 0.97, mismatch.inertia_scale: 1.06}
      - {roof.incline_deg: 11.3, roof.profile.kind: trapezoidal, mismatch.thrust_scale: 1.02, mismatch.inertia_scale: 0.93}
      - {roof.incline_deg: 11.3, roof.profile.kind: trapezoidal, mismatch.thrust_scale: 1.04, mismatch.inertia_scale: 1.01}
      - {roof.incline_deg: 20.6, roof.profile.kind: trapezoidal, mismatch.thrust_scale: 0.96, mismatch.inertia_scale: 0.97}
      - {roof.incline_deg: 20.6, roof.profile.kind: trapezoidal, mismatch.thrust_scale: 1.01, mismatch.inertia_scale: 1.08}
      - {roof.incline_deg: 20.6, roof.profile.kind: trapezoidal, mismatch.thrust_scale: 1.03, mismatch.inertia_scale: 0.92}
      - {roof.incline_deg: 30.5, roof.profile.kind: trapezoidal, mismatch.thrust_scale: 0.98, mismatch.inertia_scale: 1.03}
      - {roof.incline_deg: 30.5, roof.profile.kind: trapezoidal, mismatch.thrust_scale: 1.05, mismatch.inertia_scale: 0.95}
      - {roof.incline_deg: 30.5, roof.profile.kind: trapezoidal, mismatch.thrust_scale: 0.95, mismatch.inertia_scale: 1.09}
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
  - name: two-contacts
    description: "the paper's 2 contacts and heading-aligned plane (mode_3d off), no refining"
    base: paper-20.6
    seed: 8000
    runs: 1
    variations: *runs
    set: *hardware
    mission: {mode_3d.enabled: "off", landing.max_incline_ci95_deg: null, probing.refine_to_ci95_deg: null}
  - name: three-contacts
    description: "3 contacts (mode_3d on), no refining"
    base: paper-20.6
    seed: 8000
    runs: 1
    variations: *runs
    set: *hardware
    mission: {mode_3d.enabled: "on", landing.max_incline_ci95_deg: null, probing.refine_to_ci95_deg: null}
  - name: no-outlier-test
    description: "ours, every contact kept (the outlier threshold at its maximum)"
    base: paper-20.6
    seed: 8000
    runs: 1
    variations: *runs
    set: *hardware
    mission: {surface.outlier_sigma: 20.0}
  - name: no-pad-level
    description: "ours without the level taken on the pad"
    base: paper-20.6
    seed: 8000
    runs: 1
    variations: *runs
    set: *hardware
    mission: {surface.level_from_ground: false}
  - name: calibrated
    description: "ours on arms zeroed against a stop (uamflight servo calibrate): zero error 0.3 deg, the cited minimum, and the prior told so"
    base: paper-20.6
    seed: 8000
    runs: 1
    variations: *runs
    set:
      <<: *hardware
      hardware.joint_zero_offset_deg_std: 0.3
    mission: {surface.uncertainty.joint_zero_std_deg: 0.3}
  - name: compensated
    description: "ours, contact points corrected for the unseen deflection under the contact force and the arm's weight (model.deflection) with the profile's own compliance: stage 0.5 deg/N m on q1 and q3, link flex 0.2 mm/N as 0.0027 rad/N m at the elbow"
    base: paper-20.6
    seed: 8000
    runs: 1
    variations: *runs
    set: *hardware
    mission:
      surface.unseen_compliance_rad_per_nm.right: [0.008727, 0.0, 0.011411]
      surface.unseen_compliance_rad_per_nm.left: [0.008727, 0.0, 0.011411]
  - name: ordered-spots
    description: "ours, refining spots in the fixed order 0, +1, -1, +2, -2 body-x steps instead of the one that narrows the incline most"
    base: paper-20.6
    seed: 8000
    runs: 1
    variations: *runs
    set: *hardware
    mission: {probing.refine_spots: ordered}
  - name: normal-quantile
    description: "ours, the interval's quantile 1.96 as if the roughness variance were known (no Student t)"
    base: paper-20.6
    seed: 8000
    runs: 1
    variations: *runs
    set: *hardware
    mission: {surface.uncertainty.quantile: normal}
