"""MAVLink of the simulated PX4: the link (commands, setpoints) and the pure stream encoders."""
