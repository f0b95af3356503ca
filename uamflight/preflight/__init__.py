"""The preflight checklist (`uamflight preflight`, and `uamflight run` before it takes off)."""
