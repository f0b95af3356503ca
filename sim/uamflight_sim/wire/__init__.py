"""The wire SITL: a PX4-like MAVLink server and a Feetech bus on a pty in a child process."""
