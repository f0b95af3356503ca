"""uamflight: onboard flight software of a dual-arm aerial manipulator that lands on slanted roofs."""

__version__ = "0.1.0"
