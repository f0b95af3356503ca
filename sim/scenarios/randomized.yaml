# Randomized evaluation: 100 runs over the envelope the mission claims (0-35 deg, any roof heading).
# `uamflight campaign sim/scenarios/randomized.yaml --jobs 2` (~100 x 10 s / 2 jobs).
# Any heading needs the third contact (mode_3d on): the 2-point fit assumes the roof is aligned with the nose.
# Per run: model mismatch as in paper.yaml (thrust +-5 %, inertia +-10 %), mocap noise 1 mm, gyro noise and
# random body torque at the Scenario defaults (the real hover log), and a jittered probing start: +-0.15 m
# north/east, +-0.10 m height, about the default 0.8 m above the roof centre.
# Two wind gusts per run (faults.gusts: a world-frame force on the centre of mass), each up to 3 N per
# horizontal axis (a ~7-10 m/s gust on the ~0.1 m2 frontal area) and 0.5-2 s long, at random times in
# the probing phase (30-110 s), when a gust is most likely to be taken for a contact.
name: randomized
description: "100 runs: incline U(0, 35) deg, heading U(0, 360) deg, mismatch, probe-start jitter, gusts, mode_3d on"
seed: 6060
sets:
  - name: random
    base:            # paper-20.6 (the roof is redrawn below) with two gusts whose numbers are drawn below
      name: paper-20.6
      roof: {present: true, incline_deg: 20.6, heading_deg: 90.0, center_ned_m: [2.0, 0.0, -0.8],
             size_m: [2.0, 2.0], thickness_m: 0.1, friction: 1.0}
      seed: 20
      faults:
        gusts:
          - {at_s: 50.0, force_ned_n: [0.0, 0.0, 0.0], duration_s: 1.0}
          - {at_s: 90.0, force_ned_n: [0.0, 0.0, 0.0], duration_s: 1.0}
    mode_3d: "on"
    runs: 100
    seed: 60000
    set:
      noise.mocap_position_m: 0.001
    random:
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
