"""The PX4-like autopilot: control law (position, attitude, rate, allocation) and modes. Pure Python."""
