# Profiled roofs (issue #17): the common sheet and tile surfaces under the typical-hardware profile
# (sim/scenarios/hardware.yaml's values, cited in docs/sim-fidelity.md), each at its typical depth and
# wavelength (uamflight_sim.plant.roof_profile): corrugated 17.5 mm at 76 mm (the common metal sheet),
# shingle 10 mm courses of 135 mm, and trapezoidal 35 mm at 200 mm (the deep standing-seam sheet, the
# hardest). As randomized-hardware.yaml otherwise: 0-35 deg, any heading, model mismatch, probe-start
# jitter, two gusts, mode_3d on; 30 runs per roof.
#   uamflight campaign sim/scenarios/profiled-roofs.yaml --jobs 2
# Goal (corrugated and shingle): mean abs incline error <= 2.0 deg, >= 95 % landed on the roof.
name: profiled-roofs
description: "corrugated, shingle and trapezoidal roofs, 0-35 deg, any heading, typical hardware (30 runs each)"
seed: 1717
sets:
  - name: corrugated
    base: &base
      name: paper-20.6
      roof: {present: true, incline_deg: 20.6, heading_deg: 90.0, center_ned_m: [2.0, 0.0, -0.8],
             size_m: [2.0, 2.0], thickness_m: 0.1, friction: 1.0}
      seed: 20
      faults:
        gusts:
          - {at_s: 50.0, force_ned_n: [0.0, 0.0, 0.0], duration_s: 1.0}
          - {at_s: 90.0, force_ned_n: [0.0, 0.0, 0.0], duration_s: 1.0}
    mode_3d: "on"
    runs: 30
    seed: 71000
    set: &typical
      roof.profile.kind: corrugated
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
    random: &random
      roof.incline_deg: {uniform: [0.0, 35.0]}
      roof.heading_deg: {uniform: [0.0, 360.0]}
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
  - name: shingle
    base: *base
    mode_3d: "on"
    runs: 30
    seed: 72000
    set:
      <<: *typical
      roof.profile.kind: shingle
    random: *random
  - name: trapezoidal
    base: *base
    mode_3d: "on"
    runs: 30
    seed: 73000
    set:
      <<: *typical
      roof.profile.kind: trapezoidal
    random: *random
