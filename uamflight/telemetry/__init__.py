"""Telemetry and the ground (issue #9): Zenoh topics and commands, the MCAP flight log, offline replay.

Never imports the mission, pybullet or matplotlib; the app wires it in through `TelemetryPublisher`,
`FlightLog` and the message models.
"""
