"""The mission state machine: one coroutine per phase, reaching the world only through `uamflight.ports`."""
