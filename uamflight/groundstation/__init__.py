"""Ground side: the live monitor. Never imports the mission, pybullet or matplotlib."""
