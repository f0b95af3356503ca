# The paper's protocol (Brummelhuis et al., Results): 3 sets of 3 flights on 11.3, 20.6 and 30.5 deg roofs,
# downhill east. `uamflight campaign sim/scenarios/paper.yaml --jobs 2`.
# Noise: the Scenario defaults already match the real hover log (gyro std per axis, bias walk, random body
# torque) and the mocap (1 mm). Each run draws its own model mismatch, as the real vehicle is never the
# app's model: thrust coefficient +-5 %, body inertia +-10 %. Seeds and draws are fixed by `seed:` below
# and each set's `seed:`, so the campaign is reproducible run by run.
# mode_3d is the mission config's (auto): the product as it flies, not the paper's 2-point fit.
name: paper
description: "paper protocol: 11.3 / 20.6 / 30.5 deg, 3 runs each, noise as the real log, +-5 % thrust, +-10 % inertia"
seed: 2025
sets:
  - name: "11.3"
    base: paper-11.3
    runs: 3
    seed: 1100
    set:
      noise.mocap_position_m: 0.001
    random: &mismatch
      mismatch.thrust_scale: {uniform: [0.95, 1.05]}
      mismatch.inertia_scale: {uniform: [0.90, 1.10]}
  - name: "20.6"
    base: paper-20.6
    runs: 3
    seed: 2000
    set:
      noise.mocap_position_m: 0.001
    random: *mismatch
  - name: "30.5"
    base: paper-30.5
    runs: 3
    seed: 3000
    set:
      noise.mocap_position_m: 0.001
    random: *mismatch
