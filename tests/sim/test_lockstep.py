"""uamflight_sim.inprocess.lockstep.first_step_at: the step a SimClock deadline falls due at, exactly as
SimulatedSystem counts time."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from uamflight_sim.inprocess.lockstep import first_step_at

DT = 0.001


@given(st.integers(min_value=0, max_value=10_000_000))
def test_a_deadline_on_a_step_end_is_that_step(k: int) -> None:
    assert first_step_at(k * DT, DT) == k


@given(st.floats(min_value=0.0, max_value=1.0e4, allow_nan=False))
def test_the_first_step_at_or_after_the_deadline(t: float) -> None:
    k = first_step_at(t, DT)
    assert k * DT >= t and (k == 0 or (k - 1) * DT < t)
