"""The perfect-inverse oracle (simulation only) and the simulated wire's truth it reads.

Thesis context: the adaptive inverse controllers of Ch. V-D (Figs. 19-20) put an inverse
hysteresis model in front of a temperature loop. How good can that structure be at best? The
oracle answers it on the simulated wire: its temperature command is the temperature at which
the wire's *true* hysteresis, from its *present* state, gives the reference,

    T_cmd = H_true^-1(r | the wire's state now)     (MartensiteHysteresis.temperature_for)

fed through the same inner temperature PID as the inverse controllers. Whatever tracking error
remains is the temperature loop's and the sensors': the "perfect-inverse floor" of the error
budget (:mod:`smaexp.analysis.error_budget`). It is not a controller a lab can build (it reads
the simulated wire's hidden state every step), so it only accepts a
:class:`~smaexp.plants.sma.SimulatedWire`.

:class:`WireTruth` is the displacement <-> martensite-fraction map of a simulated wire,
``d = d0 + d1 xi`` (:func:`~smaexp.plants.transformation.displacement_coefficients`, from the
wire's public parameters and its present load), plus its hysteresis object.
"""

from __future__ import annotations

import math
from typing import Mapping

from smaexp.control.pid import TemperaturePID
from smaexp.errors import SpecError
from smaexp.plants.thermal import WireParams
from smaexp.plants.transformation import GRAVITY_M_S2, StrokeParams, displacement_coefficients
from smaexp.protocols import Channel

__all__ = ["WireTruth", "OracleInverseController", "FastestCoolingBound"]


def _params(cls, value):
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    return cls(**dict(value))


class WireTruth:
    """The true displacement map of a :class:`~smaexp.plants.sma.SimulatedWire` (live: reads
    the wire's present hysteresis state and load).

    ``displacement(xi) = d0 + d1 xi`` (mm), d1 < 0 (martensite is the long, cold wire);
    ``probe(T)``: the displacement (mm) the wire would reach by a monotone move from its
    present state to temperature ``T`` (deg C); ``temperature_for(d)``: the temperature at
    which that move first reaches displacement ``d`` (the perfect inverse).
    """

    def __init__(self, plant):
        from smaexp.plants.sma import SimulatedWire

        if not isinstance(plant, SimulatedWire):
            raise SpecError(f"needs the simulated wire (plant kind simulated_wire), got "
                            f"{type(plant).__name__}", key="kind")
        self.plant = plant
        self.hysteresis = plant.hysteresis
        self._wp = _params(WireParams, plant.wire)
        self._sp = _params(StrokeParams, plant.stroke)
        self._mass = None
        self._coefficients()
        from smaexp.plants.sensors import THERMOCOUPLE, SensorParams

        self._tcp = _params(SensorParams, plant.thermocouple if plant.thermocouple is not None
                            else THERMOCOUPLE)

    def _coefficients(self) -> tuple[float, float]:
        m = self.plant.mass_g
        if m != self._mass:
            wp = self._wp
            self._d0, self._d1 = displacement_coefficients(
                wp.length_mm, wp.area_m2, m * 1e-3 * GRAVITY_M_S2,
                self.plant.load_g * 1e-3 * GRAVITY_M_S2, self._sp)
            self._mass = m
        return self._d0, self._d1

    def displacement(self, xi: float) -> float:
        d0, d1 = self._coefficients()
        return d0 + d1 * xi

    def probe(self, temperature_c: float) -> float:
        """Displacement (mm) after a monotone move from the present state to ``temperature_c``."""
        d0, d1 = self._coefficients()
        return d0 + d1 * self.hysteresis.probe(temperature_c)

    def reading_for(self, temperature_c: float) -> float:
        """What the wire's thermocouple reads, settled, with the wire held at ``temperature_c``
        (:meth:`~smaexp.plants.sensors.SensorParams.steady_state` about the present ambient):
        the command in the units the inner loop regulates. The identity for the default sensor."""
        p = self._tcp
        if p.coupling == 1.0 and p.gain_error == 0.0 and p.offset == 0.0:
            return temperature_c
        return p.steady_state(temperature_c, self.plant.ambient_c)

    def temperature_for(self, displacement_mm: float) -> float:
        """Temperature (deg C) at which a monotone move from the present state first gives
        ``displacement_mm`` (beyond the stroke: where the stroke ends)."""
        d0, d1 = self._coefficients()
        return self.hysteresis.temperature_for((displacement_mm - d0) / d1)


class OracleInverseController:
    """Perfect-inverse controller (simulation only): ``T_cmd = S(H_true^-1(r | present state))``
    (see the module docstring; ``S`` the thermocouple's settled reading of a wire temperature,
    :meth:`WireTruth.reading_for`, so that the command is in the units of the temperature the
    inner loop regulates, as an inverse model's is), clipped to ``[ambient_c, max_temperature_cmd_c]``, then the
    inner :class:`~smaexp.control.pid.TemperaturePID` on the *measured* temperature.

    Channels: ``temperature_cmd`` (deg C) and the inner loop's ``temp_pid_p/_i/_d``. A
    non-finite reference holds the last command. After a wire break the command is the lower
    clip (the wire no longer moves).
    """

    kind = "oracle"

    def __init__(self, truth: WireTruth, *, temp_pid: TemperaturePID | None = None,
                 ambient_c: float = 20.0, max_temperature_cmd_c: float = 100.0):
        if not isinstance(truth, WireTruth):
            raise SpecError(f"truth must be a WireTruth, got {type(truth).__name__}", key="plant")
        self.truth = truth
        self.temp_pid = temp_pid if temp_pid is not None else TemperaturePID(
            kp=1.6, ki=0.5, prefix="temp_pid")
        self.ambient_c = ambient_c
        self.max_temperature_cmd_c = max_temperature_cmd_c
        lo, hi = float(ambient_c), float(max_temperature_cmd_c)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise SpecError(f"need a finite ambient_c < max_temperature_cmd_c, got {ambient_c!r}"
                            f" and {max_temperature_cmd_c!r}", key="max_temperature_cmd_c")
        self._lo, self._hi = lo, hi
        self.channels = (Channel("temperature_cmd", "degC", "command",
                                 "perfect inverse: temperature giving the reference from the "
                                 "wire's true present state"),
                         *self.temp_pid.channels)
        self._pk = self.temp_pid._keys
        self.reset()

    def reset(self) -> None:
        self.temp_pid.reset()
        self._tc = self._lo

    def step(self, t: float, reference: float, meas: Mapping[str, float], dt: float) -> dict[str, float]:
        if self.truth.plant.broken:
            tc = self._lo
        elif reference - reference == 0.0:
            tc = self.truth.reading_for(self.truth.temperature_for(reference))
        else:
            tc = self._tc
        tc = self._lo if tc < self._lo else (self._hi if tc > self._hi else tc)
        self._tc = tc
        v = self.temp_pid.voltage(tc, meas["temperature"], dt)
        pid = self.temp_pid.pid
        kp_, ki_, kd_ = self._pk
        return {"voltage": v, "temperature_cmd": tc, kp_: pid.p, ki_: pid.i, kd_: pid.d}


class FastestCoolingBound:
    """The fastest-cooling reference (simulation only): full drive while the wire's *true*
    displacement is below the reference, 0 V while it is above: the fastest heating and the
    fastest (passive) cooling toward the reference at every instant, with perfect knowledge of
    the wire. Its tracking error is what the wire's own speed leaves: on the way down the
    wire must cool through its hysteresis gap at 0 V, which no controller can do faster
    (thesis Ch. VI-B: "the cooling time is around over 4 seconds"). It is the report's
    sensitivity bound; not a strict lower bound of the RMS (a controller that starts cooling
    before the reference turns trades error before the turn for less after it), but a
    controller whose error is near it is limited by the wire, not by itself.

    Reads the plant's ``displacement_true`` channel (the simulated wire's). Channel:
    ``bound_above`` (1 while the wire is above the reference, 0 V).
    """

    kind = "bound"

    def __init__(self, *, v_max: float = 7.0):
        if not (math.isfinite(v_max) and v_max > 0):
            raise SpecError(f"need a finite v_max > 0, got {v_max!r}", key="v_max")
        self.v_max = float(v_max)
        self.channels = (Channel("bound_above", "1", "state",
                                 "1 while the wire's true displacement is above the reference (0 V)"),)

    def reset(self) -> None:
        """Stateless."""

    def step(self, t: float, reference: float, meas: Mapping[str, float], dt: float) -> dict[str, float]:
        d = meas["displacement_true"]
        above = not (d < reference)  # a NaN reference or reading: 0 V
        return {"voltage": 0.0 if above else self.v_max, "bound_above": 1.0 if above else 0.0}
