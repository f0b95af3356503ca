"""The figures of the docs that a test can check cheaply (docs/figures.md: where every other one comes from).

- docs/reliability.md quotes how many bad-input cases there are: it must be the number pytest collects.
- `uamflight bench observer` (the README's per-sample cost) runs and its numbers are real. Its speed is
  wall clock on a shared machine and is not asserted here; `make figures` measures it with the host's load.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from uamflight.cli import main
from uamflight.config import load_mission

ROOT = Path(__file__).resolve().parents[1]


def test_the_bad_input_count_in_the_docs_is_the_collected_one() -> None:
    text = (ROOT / "docs" / "reliability.md").read_text()
    m = re.search(r"`tests/badinput/` \((\d+) cases", text)
    assert m, "docs/reliability.md no longer quotes the bad-input count"
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:randomly", "tests/badinput"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    collected = re.search(r"^(\d+) tests? collected", proc.stdout, re.MULTILINE)
    assert proc.returncode == 0 and collected, proc.stdout[-2000:]
    assert int(m.group(1)) == int(collected.group(1)), "update the count in docs/reliability.md"


@pytest.mark.slow
def test_bench_observer_runs_and_its_numbers_are_real(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "observer", "--quick", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    for key in ("us_per_sample", "observer_us", "detector_us", "gyro_filter_us", "replay_samples_per_s"):
        assert math.isfinite(res[key]) and res[key] > 0, (key, res)
    # Hover noise only (seeded): the spike filter drops nothing and the residual stays below the
    # detector's threshold, or the bench would time a chain that is busy reporting contacts.
    assert res["gyro_filter_dropped"] == 0
    assert 0 < res["max_abs_tau_hat_nm"] < load_mission().detector.threshold_nm, res
