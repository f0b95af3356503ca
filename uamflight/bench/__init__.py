"""Benchmarks behind `uamflight bench NAME`: the speed targets of the issues, measured on this machine."""
