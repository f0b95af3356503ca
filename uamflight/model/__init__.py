"""Pure math of the vehicle and the pipeline: numpy and the standard library only, no I/O, no clock."""
