"""The simulator of uamflight (distribution `uamflight-sim`): a PyBullet world with a PX4-like autopilot.

Rooms, lowest first (import-linter's layers contract in the root pyproject.toml): `scenario` (what the
world looks like), `px4` and `plant` (pure control law, sensors, motors, faults), `physics` (the only
pybullet importers), `system` (the simulated vehicle), `inprocess` (the app's sim backend and
`uamflight sim`), `wire` (MAVLink + servo bus in a child process, `uamflight sim --wire`), `campaign`
(many runs) and `commands` (the subcommands `uamflight` finds by entry point). Nothing in `uamflight`
imports this package.
"""
