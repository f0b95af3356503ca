"""CLI subcommands; see `uamflight.cli`."""
