"""PyBullet physics: frames, URDF, world, servos. The only modules of the simulator that import pybullet."""
