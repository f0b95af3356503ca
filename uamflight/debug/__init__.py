"""Debug hooks for tests of the service behaviour; wired in only by the CLI's hidden flags."""
