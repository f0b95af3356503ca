"""The monitor's screen and keys, without a terminal."""

from __future__ import annotations

from rich.console import Console

from uamflight.groundstation.monitor import KeyState, handle_key, render, sparkline
from uamflight.telemetry.ground import LatestStore

from .test_zenoh import _event, _stream


def _text(renderable: object) -> str:
    console = Console(record=True, width=140, color_system=None)
    console.print(renderable)
    return console.export_text()


def test_render_shows_every_part_of_the_store() -> None:
    store = LatestStore()
    for k in range(50):
        store.put("observer", _stream("observer", k * 0.01))
    for topic in ("state", "arms", "health"):
        store.put(topic, _stream(topic, 0.5))
    for topic in ("contact", "surface", "landing", "log"):
        store.put(topic, _event(topic, 0.5))
    store.set_alive(True)
    out = _text(render(store.snapshot(), "v1", KeyState()))
    for needle in (
        "vehicle v1",
        "ALIVE",
        "phase probe",
        "battery 24.80 V 80 %",
        "+0.100",
        "-0.200",
        "threshold 0.40 N m",
        "ARMED",
        "incline 11.5 deg",
        "right",
        "(+1.00, +0.00, +1.60)",
        "touchdown",
        "flight:ok",
        "250 Hz",
        "event at 0.5",
        "a abort",
    ):
        assert needle in out, needle


def test_render_of_an_empty_store_says_so() -> None:
    out = _text(render(LatestStore().snapshot(), "v9"))
    assert "no state yet" in out and "no estimate yet" in out and "unknown" in out


def test_sparkline_marks_samples_over_the_threshold() -> None:
    line = sparkline([0.0, 0.1, 0.5, -0.6], threshold=0.4)
    assert line.plain[0] == "▁" and len(line.plain) == 4
    red = [span for span in line.spans if "red" in str(span.style)]
    assert [(s.start, s.end) for s in red] == [(2, 3), (3, 4)]


def test_abort_needs_a_confirming_key() -> None:
    s, cmd = handle_key(KeyState(), "a")
    assert cmd is None and s.pending == "abort" and "y" in s.message
    s2, cmd = handle_key(s, "n")
    assert cmd is None and s2.pending is None and "cancelled" in s2.message
    s, _ = handle_key(KeyState(), "c")
    s, cmd = handle_key(s, "y")
    assert cmd == "confirm" and s.pending is None
    s, cmd = handle_key(KeyState(), "y")
    assert cmd is None, "y alone sends nothing"
    s, _ = handle_key(s, "q")
    assert s.quit


def test_render_shows_the_planes_interval_when_it_has_one() -> None:
    store = LatestStore()
    surface = _event("surface", 0.5)
    store.put("surface", surface.model_copy(update={"incline_ci95_deg": 1.94, "heading_ci95_deg": 3.2}))
    out = _text(render(store.snapshot(), "v1", KeyState()))
    assert "incline 11.5 +- 1.9 deg" in out and "+- 3 deg" in out
