# Mission and pipeline parameters. Defaults are the seed system's flight values (shared
# notes/seed-system.md) unless a comment says why we differ. SI units; frames: world NED, body FRD.
takeoff_altitude_m: 1.1            # seed mission

approach:
  # Probing start above the roof, world NED [m] (SITL scenarios override it with the roof's place).
  probe_start_ned_m: [1.0, 0.0, -1.5]
  yaw_deg: 0.0

probing:
  direction_body: [0.0, -0.2, 1.0]   # down, slightly inward; mirrored in y for the left arm
  speed_m_s: 0.15                     # seed: 0.05 (0.01 in another version); docs/sensing.md
  arm_move_speed_rad_s: 0.8           # every arm move (seed: 0.1-0.5 rad/s), capped by vehicle.yaml
  # Stroke start points. The seed's (0, +-0.35, 0.1) lies inside the inner hole of the workspace
  # (0.455 m from the pivot in the pivot plane), so we start further out and lower.
  start_body_m:
    right: [0.0, 0.40, 0.25]
    left: [0.0, -0.40, 0.25]
  pose_q_rad:
    right: [1.0472, 0.0, 1.6]         # (pi/3, 0, 1.6)
    left: [-1.0472, 0.0, -1.6]
  workspace_margin_m: 0.02
  first_arm: auto
  max_contacts: 7                     # the probing budget (6 left 2 of 100 randomized-hardware roofs unsure)
  refine_spots: designed              # the spot that narrows the incline most (or: ordered)
  refine_to_ci95_deg: 2.5             # probe more while the incline's 95 % half-width is wider
  refine_margin_m: 0.06               # a refining stroke starts this far before the predicted touch
  # Contact confirmation (docs/reliability.md): after a torque event the stroke goes on for 0.4 s, the arm
  # presses on; the residual about the event's axis (its sign), averaged over the last 0.1 s, must be at
  # least 0.4 x threshold and 0.3 x its peak since the event. A real contact's residual stays or grows
  # (the roof pushes back); a false impulse decays with 1/K = 0.1 s.
  confirm_s: 0.4
  confirm_fraction: 0.4
  confirm_peak_ratio: 0.3
  # Press guard: a stroke whose torque residual exceeds this is pressing on something (the normal press
  # while confirming peaks at 1.3-1.6 N m on the hardware profile); it stops and the end-effector is the
  # contact, instead of pressing on to the workspace end.
  max_press_torque_nm: 2.0

search:
  step_down_m: 0.1                    # seed: hover 0.1 m lower and probe again
  max_depth_m: 0.6
  # One step lower, an arm's stroke that found nothing is free air but for its last part: the arm moves
  # there at servo speed and strokes slowly from there (the seed strokes the whole way each time).
  skip_free_air: true
  free_air_margin_m: 0.06

after_contact:
  climb_m: 0.4                        # seed: climb 0.4 m
  raise_arm_m: 0.2                    # seed: raise the contacted arm 0.2 m (at least, here)
  raised_q_rad:                       # arm up and to its side: clears a 45 deg roof on the uphill side
    right: [0.35, 0.0, 0.5]
    left: [-0.35, 0.0, -0.5]
  # Not the seed's: the arm backs off 0.08 m along its stroke, and the vehicle climbs only as far as the
  # swing to the raised pose needs to clear any roof up to 45 deg through the contact point by 0.05 m
  # (plus the end-effector's radius): 0 to 0.14 m instead of 0.4 m, and no way back down when 0. The
  # contact before the 3-D shift goes straight back along its stroke (the shift starts both arms there).
  short_lift: true
  retreat_m: 0.08
  swing_max_incline_deg: 45.0
  swing_margin_m: 0.05

mode_3d:
  enabled: auto                       # a third contact when the roof is not heading-aligned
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
  threshold_nm: 0.4                   # seed flight value; 6-8 sigma of the real hover residual
  hysteresis_nm: 0.1
  min_duration_s: 0.01
  refractory_s: 1.2                   # seed debounce

# The servo-load contact channel (issue #18, uamflight/model/load.py): the probing arm's servo currents,
# less its own weight (link masses at their midpoints, gravity from the attitude), the load of the body's
# angular and linear acceleration (inertia: full; a bump turns the vehicle, a gust pushes it, and the
# arm's inertia loads its joints) and the free-air load it learns at each stroke's start, give the force
# pushing back along the stroke, each joint weighed by its current noise. A contact: that force above threshold_n for
# min_samples bus samples; confirmed when it stays confirm_s and the body torque residual agrees.
load_detector:
  enabled: true
  threshold_n: 0.4                    # noise ~0.06 N on the hardware profile; 0.3 took gusts (randomized-hardware)
  hysteresis_n: 0.15
  average_samples: 4
  min_samples: 3
  # full: the body's linear acceleration too (from the estimate's velocity): an 8 N gust's acceleration
  # loads the stroking arm like a push (faults.yaml gust-005 at 0.1 m/s strokes with angular: a false
  # contact, 15.6 deg off; full lands it)
  inertia: full
  accel_time_constant_s: 0.03
  settle_s: 0.1                       # a stroke's start-up transient is not free-air load
  bias_window_s: 0.2                  # its median is the free-air load (a current spike does not set it)
  baseline_time_constant_s: 2.0       # the weight model's error drifts along a stroke: tracked while quiet
  max_bias_n: 2.0                     # a servo reading 0 A sets the free-air load off by its whole weight: off
  stuck_current_a: 0.05
  # Confirmation: the force stays (its mean over the window's last quarter >= 0.5 x threshold and >= 0.3 x
  # its peak) and the body residual along the moment it gives is at least 0.25 x that moment. What the
  # inertia term leaves of a 0.15 s bump reverses as the vehicle turns back: the window outlasts it.
  confirm_s: 0.25
  confirm_fraction: 0.5
  confirm_peak_ratio: 0.3
  torque_agreement: 0.25
  torque_agreement_min_nm: 0.0

localization:
  angle_gate_deg: 45.0                # seed
  still_speed_m_s: 0.005
  min_point_separation_m: 0.01        # seed: reject points closer than 1 cm

surface:
  max_residual_m: 0.02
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
  # The autopilot's level residual (0.2-2 deg) tilts every contact point: the attitude's mean roll and pitch
  # on the pad before take-off are taken as that residual. ASSUMES a level take-off pad (a lab floor).
  level_from_ground: true
  level_window_s: 1.0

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
  # The landing waits for confidence: probe more (probing.refine_to_ci95_deg, up to probing.max_contacts),
  # then refuse a plane whose incline's 95 % half-width is still wider than this (plane_uncertain). A deep
  # trapezoidal sheet (35 mm) keeps 2.9-3.3 deg after 6 contacts (randomized-hardware); its landing tilt is
  # set by the joint zero errors (3-6 deg), not by that. The seed landed on any plane (null).
  max_incline_ci95_deg: 3.5
  descend_speed_m_s: 0.1              # seed (the whole way down)
  # Not the seed's: the planned landing knows the roof, so down to 0.3 m over the planned touchdown at
  # 0.3 m/s (PX4's MPC_LAND_SPEED default is 0.7), then at the seed's 0.1; the arms swing to their
  # landing pose during the align's last leg, 1 m over the contacts' centroid, not after it.
  fast_descend_speed_m_s: 0.3
  slow_above_touchdown_m: 0.3
  set_arms_in_flight: true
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
