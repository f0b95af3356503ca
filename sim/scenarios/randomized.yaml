# Randomized evaluation: 64 runs over the envelope the mission claims (0-35 deg, any roof heading).
# `uamflight campaign sim/scenarios/randomized.yaml --jobs 2` (~64 x 13 s / 2 jobs).
# Any heading needs the third contact (mode_3d on): the 2-point fit assumes the roof is aligned with the nose.
# Per run: model mismatch as in paper.yaml (thrust +-5 %, inertia +-10 %), mocap noise 1 mm, gyro noise and
# random body torque at the Scenario defaults (the real hover log), and a jittered probing start: +-0.15 m
# north/east, +-0.10 m height, about the default 0.8 m above the roof centre.
# No gusts: the Scenario has no gust/wind field yet (only the band-limited random body torque of `noise`).
name: randomized
description: "64 runs: incline U(0, 35) deg, heading U(0, 360) deg, mismatch, probe-start jitter, mode_3d on"
seed: 6060
sets:
  - name: random
    base: paper-20.6
    mode_3d: "on"
    runs: 64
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
