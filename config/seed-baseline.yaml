# The seed system as a baseline (issue 16, item 2): config/mission.yaml with the authors' method where
# their flight code differs from ours (shared notes/seed-system.md, notes/hardware-errors.md section 0,
# and their mission director md_flight_mission.py at mbrummelhuis/manipulator_assisted_landing 488db55).
# `uamflight sim --mission config/seed-baseline.yaml`, `uamflight campaign FILE --mission ...`.
# Only the keys marked "SEED:" differ from config/mission.yaml (tests/mission/test_seed_baseline.py
# checks that). Everything else is our pipeline: the observer is ours (the correct discrete momentum
# observer with its bias calibration, not the seed's unit-gain sum), arms probe one at a time (the seed
# strokes both together; the uphill arm touches first there), and a stroke ends 2 cm inside full reach.
takeoff_altitude_m: 1.1            # seed mission

approach:
  # Probing start above the roof, world NED [m] (SITL scenarios override it with the roof's place).
  probe_start_ned_m: [1.0, 0.0, -1.5]
  yaw_deg: 0.0
  # The seed probes at one fixed altitude (contact_altitude -0.8 m in the lab) and its planner does not
  # see the vehicle move between two contacts: a search step between them enters as step/baseline
  # (0.1 m over 0.8 m: 7 deg). From 0.35 m above the roof's centre both of its arms reach the paper's
  # three roofs (downhill to the right, as in paper-*.yaml) at that one altitude, as they did in the
  # lab (9/9 landings). ASSUMPTION: the lab roof's height is not documented.
  above_roof_m: 0.35                  # SEED: a fixed probing altitude the roof was set up for
  # There the stowed uphill foot (0.45 m out, 0.11 m down) would be in a 30.5 deg roof: the seed moved
  # its arms to the probing start at take-off altitude, then flew to the probing location.
  arms_out: before_crossing           # SEED: arms unfold above the take-off point

probing:
  direction_body: [0.0, -0.2, 1.0]   # down, slightly toward body -y
  mirror_left: false                  # SEED: both arms advance along the same body direction
  speed_m_s: 0.05                     # SEED: 0.05 (0.01 in another version)
  arm_move_speed_rad_s: 0.5           # SEED: 0.1-0.5 rad/s
  # Stroke start points: where the seed's arms really start. Its nominal (0, +-0.35, 0.1), turned
  # about x by the probing direction's 11.3 deg, lies inside the workspace's inner hole (0.456 m from
  # the pivot); its IK solution there needs |q3| = 2.19 rad, the controller clips q3 to 1.85, and the
  # stroke starts from the measured pose (md_flight_mission.py: xyz_setpoint = FK(positions)).
  start_body_m:                       # SEED: (0, 0.414, 0.192), (0, -0.456, 0.018), just outside the hole
    right: [0.0, 0.415, 0.193]
    left: [0.0, -0.457, 0.018]
  pose_q_rad:
    right: [1.0472, 0.0, 1.6]         # (pi/3, 0, 1.6)
    left: [-1.0472, 0.0, -1.6]
  workspace_margin_m: 0.02
  blocked_lag_m: 0.0                  # SEED: no blocked channel (torque contacts only)
  first_arm: auto
  max_contacts: 7                     # the probing budget (6 left 2 of 100 randomized-hardware roofs unsure)
  refine_spots: designed              # the spot that narrows the incline most (or: ordered)
  refine_to_ci95_deg: null            # SEED: no refining
  refine_margin_m: 0.06               # a refining stroke starts this far before the predicted touch
  # Contact confirmation (docs/reliability.md): after a torque event the stroke goes on for 0.4 s, the arm
  # presses on; the residual about the event's axis (its sign), averaged over the last 0.1 s, must be at
  # least 0.4 x threshold and 0.3 x its peak since the event. A real contact's residual stays or grows
  # (the roof pushes back); a false impulse decays with 1/K = 0.1 s.
  confirm_s: 0.0                      # SEED: no confirmation, the first event is the contact
  confirm_fraction: 0.4
  confirm_peak_ratio: 0.3
  # Press guard: a stroke whose torque residual exceeds this is pressing on something (the normal press
  # while confirming peaks at 1.3-1.6 N m on the hardware profile); it stops and the end-effector is the
  # contact, instead of pressing on to the workspace end.
  max_press_torque_nm: 2.0

search:
  step_down_m: 0.1                    # seed: hover 0.1 m lower and probe again
  max_depth_m: 0.6

after_contact:
  climb_m: 0.4                        # seed: climb 0.4 m
  # The seed lifts the arm to 0.2 m above its nominal start, not above the contact; from its start
  # near body level (the left arm's at 0.02 m) the raised pose is only 0.10-0.17 m above a contact made
  # early in the stroke. The 0.4 m climb clears the roof first.
  raise_arm_m: 0.05                   # SEED: the raised pose clears the contact by this much at least
  raised_q_rad:                       # arm up and to its side: clears a 45 deg roof on the uphill side
    right: [0.35, 0.0, 0.5]
    left: [-0.35, 0.0, -0.5]

mode_3d:
  enabled: "off"                      # SEED: 2-point plane only (the 3-point code was not flown)
  shift_m: 0.25

observer:
  gain_rad_s: 10.0                    # notes A4: LAAS uses 10 s^-1; latency 51 ms for 0.4 of 1 N m
  motor_lag: {enabled: true, time_constant_s: 0.04}
  arm_compensation: true
  bias_calibration: {enabled: true, window_s: 1.0}
  max_gap_s: 0.1                      # a longer gyro gap re-references the momentum (no blind integration)

gyro_filter:                          # rate-step filter before the observer: one-sample spikes are dropped
  max_step_rad_s: 1.0                 # hover sample-to-sample noise 0.02-0.06 rad/s; 0 switches it off
  rereference_after_samples: 3        # 3 outlying samples that agree with each other: a real step

detector:
  axes: [x]                           # seed: roll axis only
  mode: per_axis
  threshold_nm: 0.75                  # SEED: |tau_x| > 0.75 N m (flight_mission.launch.py)
  hysteresis_nm: 0.1
  min_duration_s: 0.01
  refractory_s: 1.2                   # seed debounce
  ewma_alpha: 0.15                    # SEED: EWMA alpha 0.15 ...
  ewma_rate_hz: 100.0                 # SEED: ... at their 100 Hz observer loop (T = 61.5 ms)

localization:
  angle_gate_deg: 45.0                # seed
  still_speed_m_s: 0.005
  min_point_separation_m: 0.01        # seed: reject points closer than 1 cm
  joint_state_rate_hz: 25.0           # SEED: /servo/out/state at 25 Hz (the driver polls at 50 Hz)

surface:
  max_residual_m: 0.02
  planner_frame: yaw_only_body_points # SEED: body points turned by the yaw only (landing_planner 2D)
  # The error sources the plane's 95 % interval (incline_ci95_deg) propagates, one std each; typical
  # hardware values of docs/sim-fidelity.md (deflection an ASSUMPTION), see PlaneUncertaintyConfig.
  uncertainty:
    joint_zero_std_deg: 1.0           # power-up homing, once per flight and joint
    joint_deflection_std_deg: 0.3     # unseen stage backlash / compliance, link flex, per contact
    level_std_deg: 0.5                # roll and pitch bias after level calibration
    yaw_std_deg: 1.0                  # mocap rigid-body yaw misalignment
    position_std_m: 0.0015            # mocap 1 mm noise + 15 ms latency at ~0.05 m/s drift
    roughness_std_m: 0.008            # the roof is unknown: corrugated 6, trapezoidal 14, shingle 3 mm std
    roughness_prior_dof: 2.0          # the residuals of 2 extra contacts weigh as much as that prior
    quantile: student_t               # the roughness is estimated: a t quantile (or: normal, 1.96)
  # Joint compliance the encoders do not see (stage beyond the servo; link flex as elbow compliance) per
  # joint [rad/N m]: contact points corrected for it under the contact force. 0: not measured, no correction.
  unseen_compliance_rad_per_nm:
    right: [0.0, 0.0, 0.0]
    left: [0.0, 0.0, 0.0]
  outlier_sigma: 4.0                  # with 5+ contacts, leave out one this far off the others' plane
  level_from_ground: false           # SEED: the autopilot's level calibration only

landing:
  approach_height_m: 1.0              # seed: start point 1.0 m above the centroid
  heading: downhill                   # seed: yaw = atan2(n_y, n_x), face downhill
  ee_forward_m: 0.18                  # seed: end-effectors at body (0.18, +-0.45, z)
  ee_lateral_m: 0.45
  ee_forward_reach_m: 0.18
  # Refuse steeper roofs. The arms reach a 48 deg landing pose, and the SITL lands at 36, 38 and 40 deg
  # (friction 1.0); 38 keeps 3 deg above the claimed 0-35 deg envelope so an estimate a few tenths of a
  # degree high on a 35 deg roof is not refused, and stays 2 deg under the steepest landing flown.
  max_incline_deg: 38.0
  min_contacts: 2
  max_incline_ci95_deg: null          # SEED: lands on the plane of its two contacts, however sure
  descend_speed_m_s: 0.1              # seed
  # x = 0.18 is out of reach on flat ground with q2 in +-0.6 rad: step back toward the stowed pose.
  ee_forward_min_m: 0.05
  ee_forward_step_m: 0.01

geofence:                             # seed: setpoints clipped to a +-3 m box
  min_ned_m: [-3.0, -3.0, -3.0]
  max_ned_m: [3.0, 3.0, 0.5]

timeouts:
  preflight_s: 30.0
  takeoff_s: 20.0
  approach_s: 30.0
  probe_s: 300.0
  plan_s: 5.0
  align_s: 30.0
  set_arms_s: 30.0
  land_s: 60.0
  confirmation_s: 120.0
  setpoint_tolerance_m: 0.05

failsafe:
  action: land_in_place
  hold_s: 2.0

battery:
  min_remaining: 0.2                  # abort and fly home below 20 % (the report's battery_remaining)

require_confirmation: false           # the seed needed an operator; off by default in SITL
