"""Open-loop duty drive: the reference is a PWM duty (0..1), for identification runs and for
replaying a PWM rig's recorded duty on a simulated wire.

:class:`OpenLoopDuty` commands the voltage whose duty of equal mean power is the reference:
``V = supply_v sqrt(duty)``, the inverse of the PWM actuator's ``duty = (V / supply_v)^2``
(:mod:`smaexp.plants.actuators`). On a PWM plant with the same supply the plant applies the
reference duty (to rounding, about 1e-16 relative); on a voltage-driven plant the voltage of the
same mean power. A non-finite reference repeats the last command (0 before the first).
"""

from __future__ import annotations

import math
from typing import Mapping

from smaexp.protocols import Channel

__all__ = ["OpenLoopDuty"]


class OpenLoopDuty:
    """No feedback: reference duty d (clipped to [0, max_duty]) -> voltage supply_v sqrt(d)."""

    channels: tuple[Channel, ...] = ()

    def __init__(self, supply_v: float, max_duty: float = 1.0):
        self.supply_v = supply_v
        self.max_duty = max_duty
        if isinstance(supply_v, bool) or not (isinstance(supply_v, (int, float))
                                               and math.isfinite(supply_v) and supply_v > 0):
            raise ValueError(f"supply_v must be a voltage > 0, got {supply_v!r}")
        if isinstance(max_duty, bool) or not (isinstance(max_duty, (int, float)) and 0 < max_duty <= 1):
            raise ValueError(f"max_duty must be in (0, 1], got {max_duty!r}")
        self._vs = float(supply_v)
        self._hi = float(max_duty)
        self._v = 0.0

    def reset(self) -> None:
        self._v = 0.0

    def step(self, t: float, reference: float, meas: Mapping[str, float], dt: float) -> dict[str, float]:
        d = reference
        if d - d == 0.0:  # finite
            d = 0.0 if d < 0.0 else (self._hi if d > self._hi else d)
            self._v = self._vs * math.sqrt(d)
        return {"voltage": self._v}
