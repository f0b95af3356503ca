# The application run against the in-process PyBullet world (`uamflight sim`).
vehicle_id: sim
vehicle_file: vehicle.yaml
mission_file: mission.yaml
flight: {type: sim}
arms: {type: sim}
telemetry:
  enabled: false
  listen: ["tcp/127.0.0.1:7447"]
