"""Subcommands of `uamflight` from this distribution (`sim`, `campaign`, `plot`), found by entry point."""
