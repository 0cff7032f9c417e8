"""How the controllers' voltage command reaches the simulated wire: a linear voltage drive or PWM.

The controllers command a voltage V everywhere (``smaexp.protocols``). Two drives turn it into
heating power in the wire of resistance R (eq. 31, ``Q = V^2 / R``):

=========  ==========================================================================
kind       what the wire gets
=========  ==========================================================================
voltage    the voltage itself (saturated to the plant's ``supply_v`` range): P = V^2 / R.
           The thesis rig (Ch. V-A): dSPACE output through a power transistor.
pwm        a PWM switch on a supply of ``supply_v`` volts with the duty of equal mean
           power, ``duty = (V / supply_v)^2`` clipped to ``[0, max_duty]``:
           P = duty supply_v^2 / R. What most lab rigs do (a MOSFET on a 24 V supply).
=========  ==========================================================================

PWM is taken as averaged: its frequency (kHz) is far above the wire's thermal bandwidth
(cooling time constant of seconds, eqs 30-33), so the wire sees the mean power. The current
the plant reports for PWM is the RMS current ``sqrt(duty) supply_v / R`` (the one that heats
the wire; voltage x current is then the mean power, as the safety interlock expects).
The dataset of a PWM plant gets a ``duty`` channel (unit "1", role "command") and the supply
voltage goes into the run's metadata (``supply_v``), as for an imported PWM rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smaexp.errors import SpecError
from smaexp.protocols import Channel

KINDS = ("voltage", "pwm")

DUTY = Channel("duty", "1", "command", "PWM duty applied to the wire (0..1), mean power "
                                       "duty x supply_v^2 / R")


@dataclass(frozen=True)
class ActuatorParams:
    """The drive: ``kind`` voltage (default, the thesis rig) or pwm with ``supply_v`` (V) and
    ``max_duty`` (0 < max_duty <= 1)."""

    kind: str = "voltage"
    supply_v: float | None = None
    max_duty: float = 1.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise SpecError(f"expected kind voltage or pwm, got {self.kind!r}", key="actuator.kind")
        if self.kind == "voltage":
            if self.supply_v is not None or self.max_duty != 1.0:
                raise SpecError("supply_v and max_duty belong to a pwm actuator (kind: pwm)",
                                key="actuator.supply_v")
            return
        v = self.supply_v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise SpecError(f"a pwm actuator needs its supply voltage supply_v > 0 (V), got {v!r}",
                            key="actuator.supply_v")
        d = self.max_duty
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not (0 < d <= 1):
            raise SpecError(f"expected 0 < max_duty <= 1, got {d!r}", key="actuator.max_duty")

    @property
    def pwm(self) -> bool:
        return self.kind == "pwm"

    def max_voltage_v(self) -> float:
        """The voltage command of full drive: ``supply_v sqrt(max_duty)`` for pwm."""
        if not self.pwm:
            raise ValueError("a voltage drive has no maximum of its own (the plant's supply_v)")
        return self.supply_v * math.sqrt(self.max_duty)

    def duty(self, voltage_v: float) -> float:
        """Duty of equal mean power for a voltage command: (V / supply_v)^2 in [0, max_duty]."""
        if not voltage_v > 0.0:  # also NaN
            return 0.0
        d = voltage_v / self.supply_v
        d = d * d
        return self.max_duty if d > self.max_duty else d

    def voltage(self, duty: float) -> float:
        """The voltage command whose duty is ``duty`` (clipped to [0, max_duty])."""
        d = min(max(float(duty), 0.0), self.max_duty) if duty == duty else 0.0
        return self.supply_v * math.sqrt(d)
