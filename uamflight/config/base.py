"""Shared pieces of the config models: the frozen strict base and bounded vector types."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors, values are immutable, NaN/inf rejected."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True)


def _finite(v: float) -> float:
    if not math.isfinite(v):
        raise ValueError("must be a finite number")
    return v


Finite = Annotated[float, AfterValidator(_finite)]
#: A position or offset component in metres, within a 100 m box (anything larger is a typo).
Meters = Annotated[float, Field(ge=-100.0, le=100.0, allow_inf_nan=False)]
Vec3 = tuple[Meters, Meters, Meters]
UnitComponent = Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)]
Dir3 = tuple[UnitComponent, UnitComponent, UnitComponent]
