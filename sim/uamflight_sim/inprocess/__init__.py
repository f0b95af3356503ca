"""The in-process simulator: the app's sim backend (ports over the system), lockstep, `uamflight sim`."""
