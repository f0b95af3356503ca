"""Plant models: sensors, motors, poses and the fault injector (faults -> effects). Pure Python."""
