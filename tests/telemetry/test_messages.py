"""Message models and `uamflight telemetry schema`."""

from __future__ import annotations

import json

import jsonschema
import pytest
from pydantic import ValidationError

from uamflight.cli import main
from uamflight.telemetry.messages import RAW_TOPICS, TOPICS, ObserverMsg

from .test_zenoh import _event, _stream


def test_schema_command_prints_every_topic(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["telemetry", "schema"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == set(TOPICS) | set(RAW_TOPICS) | {"cmd/request", "cmd/reply"}
    for topic in ("observer", "state", "arms", "health"):
        jsonschema.validate(json.loads(_stream(topic, 1.0).model_dump_json()), out[topic])
    for topic in ("contact", "surface", "landing", "log"):
        jsonschema.validate(json.loads(_event(topic, 1.0).model_dump_json()), out[topic])
    assert "tau_body_nm" in out["observer"]["properties"]


def test_unknown_fields_are_rejected() -> None:
    with pytest.raises(ValidationError):
        ObserverMsg.model_validate(
            {"t_s": 0, "tau_body_nm": [0, 0, 0], "threshold_nm": 1, "armed": 1, "tau": 2}
        )
