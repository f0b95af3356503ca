# The fault campaign (issue #11): every injectable fault over many seeds, each set with its expected outcome.
# Run: `uamflight campaign sim/scenarios/faults.yaml --jobs 2` (240 runs; --seeds K for K per set, --resume to
# continue an interrupted campaign). Exit 0 all as expected, 1 an outcome not as expected, 3 a crash, an
# unsafe ending or an incomplete flight log (docs/reliability.md, "Running the fault campaign").
#
# Format: the campaign file of uamflight/campaign/spec.py (name, seed, sets of base + set/random overrides,
# runs = seeds per set) plus one key per set that the runner compares with each run's summary
# (uamflight/campaign/expect.py; validated, unknown keys are errors):
#
#   expect:
#     outcome: landed | aborted          # summary["outcome"]; "failed" is never expected
#     reason: "" | <reason>              # summary["reason"] ("" when landed, required when aborted)
#     on_ground: true                    # summary["disarmed"] and outcome != failed: ends disarmed on the ground
#     max_abs_incline_error_deg: 3.0     # optional, landed only: |summary["incline_error_deg"]| <= it
#     action: continue | retry | re-probe | hold | abort-and-land | abort-and-fly-home
#                                        # documentation only (docs/reliability.md), never compared
#
# A run passes when outcome, reason and on_ground match, an expected landing is on the roof (summary
# "landed") and the error bound (if given) holds. The faults are
# the `faults:` section of sim/scenario.py (all off by default); every fault set uses the paper's 20.6 deg
# roof (downhill east) with the paper campaign's model mismatch. The servo-bus rates are per transaction
# attempt; with 2 retries a cycle fails with rate^3, and one failed cycle latches the servo as lost (as
# FeetechArms does): 0.005 gives P(loss in a 140 s mission) ~ 0.2 %, 0.3 loses a servo within a second.
name: faults
description: "fault injection: servo bus, dead servo, servo currents, gyro spikes, bias and silence, gusts, false contacts, roof, battery"
seed: 1111
sets:
  - name: servo-bus-low
    description: "0.5 % timeouts + 0.5 % corrupted replies per attempt: the bus retries absorb them"
    base: &roof20 {roof: {incline_deg: 20.6, heading_deg: 90.0, center_ned_m: [2.0, 0.0, -0.8]}}
    runs: 16
    seed: 11000
    set:
      faults.servo_bus.timeout_rate: 0.005
      faults.servo_bus.corrupt_rate: 0.005
    random: &mismatch
      mismatch.thrust_scale: {uniform: [0.95, 1.05]}
      mismatch.inertia_scale: {uniform: [0.90, 1.10]}
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: servo-bus-high
    description: "30 % timeouts per attempt: a servo is lost within a second of take-off"
    base: *roof20
    runs: 16
    seed: 12000
    set:
      faults.servo_bus.timeout_rate: 0.3
    random: *mismatch
    expect: {outcome: aborted, reason: servo_lost, on_ground: true, action: abort-and-land}

  - name: dead-servo
    description: "the right elbow servo (ID 13) dies at 60 s, during probing: hold, then land in place"
    base: *roof20
    runs: 16
    seed: 13000
    set:
      faults.servo_bus.dead_servo_id: 13
      faults.servo_bus.dead_at_s: 60.0
    random: *mismatch
    expect: {outcome: aborted, reason: servo_lost, on_ground: true, action: abort-and-land}

  - name: current-spikes
    # Issue #18: the load channel's 3-sample median and its confirmation keep one-sample current spikes
    # (a bus glitch, a gear tooth) from being a load; the stroke goes on listening.
    description: "one-sample current spikes of 2 A, 5 Hz, on the right pivot servo (ID 11) all flight"
    base: *roof20
    runs: 16
    seed: 22000
    set:
      faults.current.spike_servo_id: 11
      faults.current.spike_rate_hz: 5.0
      faults.current.spike_a: 2.0
    random: *mismatch
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: current-dead
    # A servo whose current sense reads 0 A (its position still works): the load channel of that arm sees
    # a reading it cannot explain and goes off for the stroke (current_stuck or bias_implausible); the
    # torque channel finds the contacts as before.
    description: "the left pivot servo (ID 1) reads 0 A from a time in probing (20..60 s) on"
    base: *roof20
    runs: 16
    seed: 23000
    set:
      faults.current.zero_servo_id: 1
    random:
      <<: *mismatch
      faults.current.zero_at_s: {uniform: [20.0, 60.0]}
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: gyro-spikes
    description: "one-sample gyro spikes, 2 Hz, 3 rad/s on a random axis (the rate-step filter drops them)"
    base: *roof20
    runs: 16
    seed: 14000
    set:
      faults.gyro.spike_rate_hz: 2.0
      faults.gyro.spike_rad_s: 3.0
    random: *mismatch
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: gyro-spikes-big
    # Without the pipeline's rate-step filter (gyro_filter, docs/reliability.md) these spikes made false
    # contacts: a 38-53 deg plane, refused or landed on. The filter drops every spike (~740 samples a run).
    description: "5 Hz, 10 rad/s one-sample spikes: the rate-step filter drops them, the mission goes on"
    base: *roof20
    runs: 16
    seed: 15000
    set:
      faults.gyro.spike_rate_hz: 5.0
      faults.gyro.spike_rad_s: 10.0
    random: *mismatch
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: gyro-bias-jump
    description: "a 1 rad/s roll-rate bias step at 68 s, late in probing"
    base: *roof20
    runs: 16
    seed: 16000
    set:
      faults.gyro.bias_jump_at_s: 68.0
      faults.gyro.bias_jump_rad_s: [1.0, 0.0, 0.0]
    random: *mismatch
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: gyro-silent
    # Issue #18: the companion's gyro stream (HIGHRES_IMU) stops for good, before the first touch or during
    # probing, while the autopilot flies on its own IMU. The torque channel is deaf; the servo channels
    # (load, blocked) find the contacts; a load event of a stroke whose gyro went silent in it is rejected
    # (load_gyro_lost: it may be the fall of a vehicle whose autopilot stopped), the blocked channel then.
    description: "the gyro stream stops for good at a time in 15..60 s (take-off to late probing)"
    base: *roof20
    runs: 16
    seed: 24000
    random:
      <<: *mismatch
      faults.gyro.silent_from_s: {uniform: [15.0, 60.0]}
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: gust
    description: "an 8 N eastward gust for 2 s during probing, at 35..45 s"
    base: {roof: {incline_deg: 20.6, heading_deg: 90.0, center_ned_m: [2.0, 0.0, -0.8]},
           faults: {gusts: [{at_s: 40.0, force_ned_n: [0.0, 8.0, 0.0], duration_s: 2.0}]}}
    runs: 16
    seed: 17000
    random:
      <<: *mismatch
      faults.gusts.0.at_s: {uniform: [35.0, 45.0]}
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: false-contact-inactive
    # 4.3 s after the first touch the other arm strokes (from 3.5-3.6 s to 5.1-5.3 s after it in these runs,
    # at 0.1 m/s with the arms at 0.8 rad/s; 7 s was inside that stroke at 0.05 m/s and 0.5 rad/s, 15 s when
    # the arm climbed 0.4 m first).
    description: "a +1 N m roll impulse (0.15 s) 4.3 s after the first touch: it points at the idle arm"
    base: {roof: {incline_deg: 20.6, heading_deg: 90.0, center_ned_m: [2.0, 0.0, -0.8]},
           faults: {false_contact: {after_first_contact_s: 4.3, torque_body_nm: [1.0, 0.0, 0.0], duration_s: 0.15}}}
    runs: 16
    seed: 18000
    random: *mismatch
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: false-contact-active
    # Localized to the probing arm; the contact confirmation (probing.confirm_s) rejects it: its residual
    # decays while the arm presses on ("unconfirmed"), and the stroke goes on probing.
    description: "a -1 N m roll impulse 4.3 s after the first touch, while the other arm strokes: it points at the probing arm"
    base: {roof: {incline_deg: 20.6, heading_deg: 90.0, center_ned_m: [2.0, 0.0, -0.8]},
           faults: {false_contact: {after_first_contact_s: 4.3, torque_body_nm: [-1.0, 0.0, 0.0], duration_s: 0.15}}}
    runs: 16
    seed: 19000
    random: *mismatch
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: re-probe}

  - name: roof-missing
    description: "no roof where the mission expects one: the search gives up and flies home"
    base: *roof20
    runs: 16
    seed: 20000
    set:
      faults.roof.missing: true
    random: *mismatch
    expect: {outcome: aborted, reason: no_roof, on_ground: true, action: abort-and-fly-home}

  - name: roof-offset-east
    description: "the roof 0.5 m east (downhill) of its configured place"
    base: *roof20
    runs: 16
    seed: 21000
    set:
      faults.roof.offset_ned_m: [0.0, 0.5, 0.0]
    random: *mismatch
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: roof-offset-north
    description: "the roof 0.5 m north of its configured place (along the ridge)"
    base: *roof20
    runs: 16
    seed: 22000
    set:
      faults.roof.offset_ned_m: [0.5, 0.0, 0.0]
    random: *mismatch
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: low-battery
    description: "the battery drains 1.6 %/s from the start: below 20 % at 50 s, during probing"
    base: *roof20
    runs: 16
    seed: 23000
    set:
      # (1 %/s from 30 s crossed 20 % at 110 s: during probing when the mission took 150 s; since e735cd6
      # the mission has landed by 90 s.)
      faults.battery.drain_start_s: 0.0
      faults.battery.drain_per_s: 0.016
    random: *mismatch
    expect: {outcome: aborted, reason: low_battery, on_ground: true, action: abort-and-fly-home}
