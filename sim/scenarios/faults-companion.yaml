# Faults of the companion computer (issue #21), on the drone's own code path: each run is `uamflight sim
# --wire` (the app with MAVSDK and the Feetech driver in this process, the world in a child, real time) with
# one fault of the computer the app runs on, injected by uamflight_sim/wire/companion.py at a set time after
# a mission phase begins. The expected endings below were written before the first run (docs/reliability.md,
# "Faults of the companion computer", has what each run did).
#
# Run: `uamflight campaign sim/scenarios/faults-companion.yaml` (12 runs, about 27 min: wire runs fly one at
# a time, in real time; the machine should be otherwise idle). CI flies the two short ones:
# `uamflight campaign sim/scenarios/faults-companion.yaml --sets loop-stall-1s,servo-unplug`.
# Same summary fields as faults.yaml: runs, outcome_as_expected, crashes, unsafe_endings, logs_incomplete
# (a log cut by the full disk its set injects counts as logs_cut_as_expected instead, when the run's
# summary names the write error).
#
# `companion:` entries (validated; `kind` chooses one):
#   loop_stall      {phase, after_s, duration_s}  the app's event loop blocked (time.sleep on the loop)
#   cpu_hog         {phase, after_s, duration_s, processes}  busy processes at nice 0 (default: one a core)
#   log_full        {when: before | during, phase, after_s}  the log file is /dev/full, or the log writer's
#                   RLIMIT_FSIZE set to what it has written (EFBIG from then on)
#   mavlink_loss    {rate}  each MAVLink datagram lost with this probability, both ways, from the start
#   mavlink_outage  {phase, after_s, duration_s}  no MAVLink either way
#   servo_unplug    {phase, after_s, duration_s}  the servo pty gone, then a new one behind the app's
#                   port symlink (the servos keep power and registers)
#   autopilot_reboot {phase, after_s, down_s}  the flight controller restarts: silent and without motor
#                   outputs for down_s (the vehicle falls), then a new boot, disarmed, its clocks and
#                   MAVLink sequence numbers from zero, its streams at their default rates
#   command_flood   {phase, after_s, duration_s, rate_hz, oversized}  forged/unsigned/malformed (and
#                   oversized) command queries from another process (uamflight_sim/wire/flood.py); the
#                   run's telemetry is turned on, on a loopback endpoint
name: faults-companion
description: "companion-computer faults on the wire path: loop stalls, CPU hog, full log disk, MAVLink loss and outage, unplugged servo adapter, autopilot reboot, command flood"
seed: 2121
sets:
  - name: loop-stall-0.1s
    description: "the loop blocked 0.1 s, 5 s into probing: setpoints resume well within COM_OF_LOSS_T (0.5 s)"
    base: &roof20 {roof: {incline_deg: 20.6, heading_deg: 90.0, center_ned_m: [2.0, 0.0, -0.8]}}
    path: wire
    seed: 21000
    companion: [{kind: loop_stall, phase: probe, after_s: 5.0, duration_s: 0.1}]
    expect: &lands {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue}

  - name: loop-stall-0.3s
    description: "0.3 s: still under COM_OF_LOSS_T; the observer gets the queued gyro samples late, in order"
    base: *roof20
    path: wire
    seed: 21100
    companion: [{kind: loop_stall, phase: probe, after_s: 5.0, duration_s: 0.3}]
    expect: *lands

  - name: loop-stall-1s
    description: "1 s: PX4's offboard-loss failsafe (hold, then land) takes over; the mission sees the autopilot leave offboard and ends"
    base: *roof20
    path: wire
    seed: 21200
    companion: [{kind: loop_stall, phase: probe, after_s: 5.0, duration_s: 1.0}]
    expect: {outcome: aborted, reason: link_error, on_ground: true, action: abort-and-land}

  - name: cpu-hog-30s
    description: "a busy process on every core for 30 s of probing (nice 0): contacts still within their bounds"
    base: *roof20
    path: wire
    seed: 21300
    companion: [{kind: cpu_hog, phase: probe, after_s: 2.0, duration_s: 30.0}]
    expect: *lands

  - name: log-full-before
    description: "the log partition full before take-off: the flight goes on, the summary names ENOSPC"
    base: *roof20
    path: wire
    seed: 21400
    companion: [{kind: log_full, when: before}]
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue, log: cut}

  - name: log-full-during
    description: "the log partition fills 10 s into probing: the log ends at its last chunk, the summary names EFBIG"
    base: *roof20
    path: wire
    seed: 21500
    companion: [{kind: log_full, when: during, phase: probe, after_s: 10.0}]
    expect: {outcome: landed, reason: "", on_ground: true, max_abs_incline_error_deg: 3.0, action: continue, log: cut}

  - name: mavlink-loss-10
    description: "10 % of MAVLink datagrams lost each way, the whole flight"
    base: *roof20
    path: wire
    seed: 21600
    companion: [{kind: mavlink_loss, rate: 0.1}]
    expect: *lands

  - name: mavlink-loss-30
    description: "30 % lost each way: gyro samples missing in runs of 1-3, setpoints still within COM_OF_LOSS_T"
    base: *roof20
    path: wire
    seed: 21700
    companion: [{kind: mavlink_loss, rate: 0.3}]
    expect: *lands

  - name: mavlink-outage-2s
    description: "no MAVLink either way for 2 s of probing: PX4's offboard-loss failsafe, then the mission ends"
    base: *roof20
    path: wire
    seed: 21800
    companion: [{kind: mavlink_outage, phase: probe, after_s: 5.0, duration_s: 2.0}]
    expect: {outcome: aborted, reason: link_error, on_ground: true, action: abort-and-land}

  - name: servo-unplug
    description: "the servo adapter unplugged 5 s into probing, back 1 s later: every servo lost, hold and land in place"
    base: *roof20
    path: wire
    seed: 21900
    companion: [{kind: servo_unplug, phase: probe, after_s: 5.0, duration_s: 1.0}]
    expect: {outcome: aborted, reason: servo_lost, on_ground: true, action: abort-and-land}

  - name: autopilot-reboot
    description: "the flight controller reboots 5 s into probing (3 s down, motors off: the vehicle falls onto the roof), then boots again disarmed, its clocks and sequence numbers from zero: the mission ends on the link loss, its sample clock starts over (no sample stamped in the past), the stream rates are asked again, it never arms again"
    base: *roof20
    path: wire
    seed: 22100
    companion: [{kind: autopilot_reboot, phase: probe, after_s: 5.0, down_s: 3.0}]
    expect: {outcome: aborted, reason: link_error, on_ground: true, action: abort-and-land}

  - name: command-flood
    description: "10 000 forged, unsigned, malformed and oversized command queries a second on Zenoh for 20 s of probing: all refused, the flight unchanged"
    base: *roof20
    path: wire
    seed: 22000
    companion: [{kind: command_flood, phase: probe, after_s: 2.0, duration_s: 20.0, rate_hz: 10000, oversized: true}]
    expect: *lands
