# The application on the drone: PX4 over MAVSDK and the Feetech servo bus.
vehicle_id: uam1
vehicle_file: vehicle.yaml
mission_file: mission.yaml
flight:
  type: mavsdk
  url: "serial:///dev/ttyAMA0:921600"
  connect_timeout_s: 10.0
  command_timeout_s: 5.0
  setpoint_rate_hz: 20.0
  imu_rate_hz: 250.0
  motor_rate_hz: 100.0
arms:
  type: feetech
  port: /dev/uamflight-servos
  baud: 1000000
  retries: 2
  cycle_hz: 100.0
  on_servo_lost: hold
telemetry:
  enabled: true
  listen: ["tcp/0.0.0.0:7447"]
event_loop: asyncio       # or uvloop (pip install 'uamflight[uvloop]'): about 0.9x the CPU, docs/cost.md
log_dir: /var/log/uamflight
log_rotate_mb: 256.0       # a long flight's log goes on in flight.1.mcap, ... past this size (null: one file)
