"""Spec section of the open-loop duty drive (``controller: {kind: open_loop_duty}``).

The reference is the PWM duty (unit "1"); the run's metrics compare it with the plant's ``duty``
drive channel (recorded in the row of its command: zero unless clipped or rounded). ``supply_v`` None takes the supply of the plant's PWM actuator (then the
plant must have one); a value drives any plant with the voltage of equal mean power.
"""

from __future__ import annotations

from typing import ClassVar, Literal, Optional

from pydantic import Field

from ..control.open_loop import OpenLoopDuty
from .base import Section


class OpenLoopDutyCtrl(Section):
    """The reference is a PWM duty (0..1); for identification runs and replays of a PWM rig."""
    kind: Literal["open_loop_duty"]
    supply_v: Optional[float] = Field(None, gt=0, description="V; None = the plant's PWM supply")
    max_duty: float = Field(1.0, gt=0, le=1, description="largest duty commanded (the reference is "
                            "clipped)", json_schema_extra={"unit": "1"})
    tracks: ClassVar[str] = "duty"
    reference_unit: ClassVar[str] = "1"

    def make(self) -> OpenLoopDuty:
        if self.supply_v is None:
            raise ValueError("open_loop_duty needs supply_v, or a plant with a pwm actuator")
        return OpenLoopDuty(self.supply_v, self.max_duty)

    def make_for(self, *, plant, loaded, path: tuple = ("controller",)) -> OpenLoopDuty:
        supply = self.supply_v
        if supply is None:
            meta = getattr(plant, "run_metadata", None)
            supply = (meta() if meta is not None else {}).get("supply_v")
        if supply is None:
            raise loaded.error("open_loop_duty needs supply_v, or a plant with a pwm actuator "
                               "(plant.actuator: {kind: pwm, supply_v: ...})", path)
        return OpenLoopDuty(supply, self.max_duty)
