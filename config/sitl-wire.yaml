# `uamflight run` against the wire-level SITL world (`uamflight sitl serve`): the drone's own composition
# root, backends and config layout, on a simulator instead of PX4 and the servo bus.
#   terminal 1: uamflight sitl serve                   # the world: MAVLink to udp 14540, servos on a pty
#   terminal 2: uamflight run --config config/sitl-wire.yaml
#   terminal 3: uamflight monitor
vehicle_id: sim                       # `uamflight monitor`'s default (--vehicle)
vehicle_file: vehicle.yaml
mission_file: mission.yaml
flight:
  type: mavsdk
  url: "udpin://127.0.0.1:14540"      # `sitl serve --mavlink-port` (default 14540, as PX4 SITL)
  connect_timeout_s: 30.0             # the world may still be loading PyBullet when the app starts
  command_timeout_s: 5.0
  setpoint_rate_hz: 20.0
  imu_rate_hz: 250.0
  motor_rate_hz: 100.0
arms:
  type: feetech
  port: /tmp/uamflight-sitl-servos    # `sitl serve --servo-link` (the pty's name changes every start)
  baud: 1000000
  retries: 2
  cycle_hz: 100.0
  on_servo_lost: hold
  # The emulated servos are a thread in a busy process, late by 30-100 ms now and then on a loaded
  # machine (a real adapter: 0.004 s).
  bus_margin_s: 0.25
telemetry:
  enabled: true
  listen: ["tcp/127.0.0.1:7447"]      # `uamflight monitor` connects here
log_dir: logs                         # flight logs (MCAP), relative to where `uamflight run` starts
# The site: `sitl serve` prints this scenario's probing start (paper-20.6's roof, centre (2, 0, -0.8) NED,
# 0.8 m above it); on the vehicle it is where the lab's roof is.
approach:
  probe_start_ned_m: [2.0, 0.0, -1.6]
  yaw_deg: 0.0
