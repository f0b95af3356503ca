# The paper's dual-arm aerial manipulator as flown (Brummelhuis, Lepora, Hamaza; Table I and the authors'
# flight code, see shared notes/seed-system.md). SI units; frames: body FRD at the CoM.
name: tud-dual-arm-uam

# 4.239 kg as flown with the 2 x 6 Ah batteries (seed system); Table I says 4.145 kg. The arm links
# (2 x (236 + 304 + 61) g = 1.202 kg) are listed per arm below, so the body is 4.239 - 1.202 kg.
body_mass_kg: 3.037

# Inertia about the CoM in body axes [kg m^2], as identified by the authors (seed observer node);
# off-diagonals ~1e-5, neglected. Arms in the probing pose.
inertia_kg_m2:
  - [0.072, 0.0, 0.0]
  - [0.0, 0.067, 0.0]
  - [0.0, 0.0, 0.128]

# Offset of the true CoM from the body origin (arm pivot) [m]; the seed system's hover bias of
# -0.04/0.04 N m corresponds to ~1 mm. Zero here: bias calibration removes what is left.
com_offset_body_m: [0.0, 0.0, 0.0]

# Central body collision box [m]: Table I length 0.352, width 0.110; height from the CAD (~0.08).
body:
  length_m: 0.352
  width_m: 0.110
  height_m: 0.08

# Rotors (PX4 order: 0 front-right ccw, 1 rear-left ccw, 2 front-left cw, 3 rear-right cw).
# Hub positions: 0.231 m along x and 0.184 m along y (seed observer moment arms; the real log's
# CA_ROTOR*_PX/PY ratio is 1.229, so x is the long arm). 5 deg tangential tilt (seed system).
rotors:
  - {position_body_m: [0.231, 0.184, 0.0], spin: ccw, tilt_deg: 5.0}
  - {position_body_m: [-0.231, -0.184, 0.0], spin: ccw, tilt_deg: 5.0}
  - {position_body_m: [0.231, -0.184, 0.0], spin: cw, tilt_deg: 5.0}
  - {position_body_m: [-0.231, 0.184, 0.0], spin: cw, tilt_deg: 5.0}

thrust:
  # Identified linear model: thrust per motor = 21.0 N x PX4 actuator_motors (0..1), re-identified when
  # the batteries changed (19.5 -> 21.0): it depends on the battery. Hover command 41.6 / 4 / 21 = 0.50,
  # matching MPC_THR_HOVER 0.5 in the real log; thrust-to-weight 2 (paper).
  kind: linear
  thrust_per_command_n: 21.0
  # Rotor drag torque / thrust [m]: "small" in the seed code (0.1e-5 there, arbitrary); 0.012 m is a
  # typical 9-inch propeller value. Yaw authority comes mostly from the 5 deg tilt.
  drag_torque_per_thrust_m: 0.012
  # First-order motor lag [s] (notes A5: 0.04-0.06 s for this class of motor).
  motor_time_constant_s: 0.04
  # For the simulator's quadratic model: kF w_max^2 = 21 N at w_max 1270 rad/s (2814 830 KV on 6S, loaded).
  kf_n_s2_rad2: 1.302e-5
  max_rotor_speed_rad_s: 1270.0

landing_gear:
  # Rear legs: foot 0.11 m below the body origin, 0.19 m behind the arm pivot (seed landing planner).
  leg_height_m: 0.11
  leg_to_pivot_m: 0.19
  feet_body_m:
    - [-0.19, 0.12, 0.11]
    - [-0.19, -0.12, 0.11]
  foot_radius_m: 0.01

pivot_separation_min_rad: 1.3   # both pivots share one ring gear (seed system)

arms:
  # Arm 1 of the authors: y > 0. Links: Table I lengths (the code uses L1 0.110) and masses.
  right:
    link_lengths_m: [0.118, 0.330, 0.273]
    link_masses_kg: [0.236, 0.304, 0.061]
    pivot_body_m: [0.0, 0.0, 0.0]
    q1: {min_rad: -3.14159, max_rad: 3.14159}
    q2: {min_rad: -0.6, max_rad: 0.6}
    q3: {min_rad: -1.85, max_rad: 1.85}
    # IDs [11, 32, 13], gear ratios servo:joint [4, 1, 2] (pivot planetary 4:1, elbow belt 2:1),
    # directions [-1, -1, -1], offsets [1.75, 0, -1.82] rad (seed driver). Paper: ST3025 / STS3250 /
    # STS3235 from body to end-effector; the pivot servo uses the STS3215 control table.
    # torque_per_amp_nm_a: stall torque / stall current at 12 V (datasheets: STS3215 1.9 N m / 2.7 A,
    # STS3250 4.9 / 3.0, STS3235 2.9 / 2.5), the servo-load contact channel's current-to-torque factor.
    servos:
      - {id: 11, gear_ratio: 4.0, direction: -1, offset_rad: 1.75, model: STS3215, torque_per_amp_nm_a: 0.70}
      - {id: 32, gear_ratio: 1.0, direction: -1, offset_rad: 0.0, model: STS3250, torque_per_amp_nm_a: 1.63}
      - {id: 13, gear_ratio: 2.0, direction: -1, offset_rad: -1.82, model: STS3235, torque_per_amp_nm_a: 1.16}
    # Seed: 0.1-0.5 rad/s. What the servos can do: the pivot (ST3025 / STS3215 at 12 V, 4.4-4.7 rad/s
    # unloaded, through 4:1) 1.1-1.17 rad/s unloaded, ~0.97 holding the whole arm level (0.33 N m of a
    # 1.9-2.9 N m stall at the servo), ~0.89 on a 3S pack at 11.1 V; the elbow (STS3235, 2:1) 2.6 and the
    # shoulder (STS3250, 1:1) 5.2. 0.8 keeps every joint below what its servo reaches loaded.
    max_joint_speed_rad_s: 0.8
    end_effector_radius_m: 0.02
    # Stowed = the flat-ground landing pose: end-effector at body (0.15, +-0.45, 0.11), level with the feet
    # (x 0.18 of the seed planner needs q2 < -0.6 on flat ground).
    stowed_q_rad: [1.1853, -0.5273, 1.6879]
  left:
    link_lengths_m: [0.118, 0.330, 0.273]
    link_masses_kg: [0.236, 0.304, 0.061]
    pivot_body_m: [0.0, 0.0, 0.0]
    q1: {min_rad: -3.14159, max_rad: 3.14159}
    q2: {min_rad: -0.6, max_rad: 0.6}
    q3: {min_rad: -1.85, max_rad: 1.85}
    # IDs [1, 2, 3], ratios [4, 1, 2], directions [1, 1, -1], offsets [-1.75, 0, 1.82] rad (seed driver).
    servos:
      - {id: 1, gear_ratio: 4.0, direction: 1, offset_rad: -1.75, model: STS3215, torque_per_amp_nm_a: 0.70}
      - {id: 2, gear_ratio: 1.0, direction: 1, offset_rad: 0.0, model: STS3250, torque_per_amp_nm_a: 1.63}
      - {id: 3, gear_ratio: 2.0, direction: -1, offset_rad: 1.82, model: STS3235, torque_per_amp_nm_a: 1.16}
    max_joint_speed_rad_s: 0.8
    end_effector_radius_m: 0.02
    stowed_q_rad: [-1.1853, -0.5273, -1.6879]
