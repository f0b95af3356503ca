"""`uamflight campaign --mission FILE`: a bad file stops before any run; a good one reaches every run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from uamflight.cli import main
from uamflight.config import CONFIG_DIR
from uamflight.errors import ConfigError
from uamflight_sim.campaign import runner

PAPER = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "paper.yaml"


def test_a_bad_mission_file_is_a_usage_error_before_flying(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bad = tmp_path / "m.yaml"
    bad.write_text("detector:\n  ewma_alpha: 2.0\n")
    monkeypatch.setattr(runner, "execute", lambda *a, **k: pytest.fail("flew with a bad mission file"))
    assert main(["campaign", str(PAPER), "--mission", str(bad), "--out", str(tmp_path / "o")]) == 2


def test_the_mission_file_reaches_every_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[dict[str, Any]] = []

    def fake_local(payloads: list[dict[str, Any]], jobs: int, hard: float) -> Any:
        seen.extend(payloads)
        yield from ()  # no run flies

    monkeypatch.setattr(runner, "_local", fake_local)
    seed = CONFIG_DIR / "seed-baseline.yaml"
    main(["campaign", str(PAPER), "--mission", str(seed), "--out", str(tmp_path / "o"), "--jobs", "1"])
    assert len(seen) == 9 and {p["mission_path"] for p in seen} == {str(seed.resolve())}
    seen.clear()
    main(["campaign", str(PAPER), "--out", str(tmp_path / "p"), "--jobs", "1"])
    assert len(seen) == 9 and {p["mission_path"] for p in seen} == {None}  # run_sim's default


def test_resume_refuses_runs_flown_with_another_mission_config(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from uamflight_sim.campaign.spec import load_and_expand

    _, specs = load_and_expand(PAPER)
    out = tmp_path / "o"
    out.mkdir()
    seed = CONFIG_DIR / "seed-baseline.yaml"
    # One finished run, flown with the seed baseline (the record's mission digest says so).
    rec = {
        "run_id": specs[0].run_id,
        "digest": specs[0].digest,
        "mission_digest": runner.mission_digest(seed),
    }
    (out / runner.RESULTS_FILE).write_text(json.dumps(rec) + "\n")
    assert len(runner.plan(specs, out, resume=True, mission_path=seed).todo) == len(specs) - 1
    with pytest.raises(ConfigError, match="another mission config"):
        runner.plan(specs, out, resume=True)  # the default mission.yaml: not the same method
