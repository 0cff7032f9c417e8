"""A second simulated wire: the same heat balance, with a KP operator model as its hysteresis.

``KPWire`` meets :class:`smaexp.protocols.Plant`. The wire temperature follows eqs (30)-(33)
(:class:`~smaexp.plants.thermal.WireThermal`, exponential integrator, no latent heat: the KP
model carries no phase fraction), and the displacement is the output of a KP model, eqs
(15)-(17), driven by the true temperature, with *given* weights. Use it to test identification
where the truth is a KP model (the thesis's Ch. IV-E setting), or to study how a controller
copes with hysteresis of a known Preisach density. The default plant stays the
phase-transformation model of :mod:`smaexp.plants.sma`, which is not the controllers' own
model in disguise.

Default weights (:func:`transformation_weights`): a Gaussian Preisach density on the KP grid,
centred on the up switch (As + Af)/2 and the down switch (Ms + Mf)/2 with spreads of a quarter
of the transformation widths, scaled so that the full stroke is ``stroke_mm``; that gives the
Fig. 2(a) loop shape with the alloy's transformation temperatures.
"""

from __future__ import annotations

import math

import numpy as np

from ..models.kp import KPModel
from .sma import CHANNELS as SMA_CHANNELS
from .sensors import LVDT, THERMOCOUPLE, NoisySensor, SensorParams
from .thermal import ThermalParams, WireParams, WireThermal
from .transformation import TransformationParams

#: the simulated wire's channels less the martensite fraction, which a KP model does not have
CHANNELS = tuple(c for c in SMA_CHANNELS if c.name != "martensite_fraction")


def transformation_weights(K: int, input_range: tuple[float, float],
                           transformation: TransformationParams = TransformationParams(),
                           stroke_mm: float = 16.7) -> np.ndarray:
    """A K x K upper-triangular weight matrix concentrated where the alloy transforms.

    Row i is the down switch s_i, column j the up switch s_j (the KP model's layout): the
    density is exp(-((s_j - alpha0)/w_a)^2 / 2 - ((s_i - beta0)/w_b)^2 / 2) with
    alpha0 = (As + Af)/2, beta0 = (Ms + Mf)/2, w_a = (Af - As)/4, w_b = (Ms - Mf)/4 (at least
    one grid step each), normalized to sum to ``stroke_mm``.
    """
    lo, hi = input_range
    s = np.linspace(lo, hi, K)
    step = (hi - lo) / (K - 1)
    tp = transformation
    a0, b0 = (tp.as_c + tp.af_c) / 2, (tp.ms_c + tp.mf_c) / 2
    wa, wb = max((tp.af_c - tp.as_c) / 4, step), max((tp.ms_c - tp.mf_c) / 4, step)
    dens = np.exp(-0.5 * ((s[None, :] - a0) / wa) ** 2 - 0.5 * ((s[:, None] - b0) / wb) ** 2)
    dens = np.triu(dens)
    total = dens.sum()
    if not total > 0:
        raise ValueError("the transformation temperatures fall outside the KP grid's input range")
    return dens * (stroke_mm / total)


class KPWire:
    """Heat balance + a KP hysteresis model (temperature, C -> displacement, mm).

    Parameters: ``model`` (a :class:`~smaexp.models.kp.KPModel` with weights, input in deg C,
    output in mm), ``wire``, ``thermal`` (dataclasses of :mod:`smaexp.plants.thermal`),
    ``thermocouple``, ``lvdt`` (:class:`~smaexp.plants.sensors.SensorParams`), ``supply_v``
    ((V_min, V_max); V_max None = Table 1's 1.75 A through the wire), ``initial_c`` (None =
    ambient), ``seed``.
    """

    channels = CHANNELS

    def __init__(self, *, model: KPModel, wire: WireParams = WireParams(),
                 thermal: ThermalParams = ThermalParams(), thermocouple: SensorParams = THERMOCOUPLE,
                 lvdt: SensorParams = LVDT, supply_v: tuple[float, float | None] = (0.0, None),
                 initial_c: float | None = None, seed: int = 0):
        self.model = model
        self.wire = wire
        self.thermal = thermal
        self.thermocouple = thermocouple
        self.lvdt = lvdt
        self.supply_v = supply_v
        self.initial_c = initial_c
        self.seed = seed
        lo, hi = supply_v
        self._lo = float(lo)
        self._hi = float(wire.max_voltage_v if hi is None else hi)
        if not 0.0 <= self._lo < self._hi:
            raise ValueError(f"supply_v must satisfy 0 <= V_min < V_max, got {supply_v!r}")
        self._th = WireThermal(wire, thermal)
        self._r = wire.resistance_ohm
        self._memory = model.new_memory()
        self._tc = NoisySensor(thermocouple)
        self._lv = NoisySensor(lvdt)
        self.reset()

    def reset(self, *, seed: int | None = None) -> dict[str, float]:
        self._amb = self.thermal.ambient_c
        t0 = self._amb if self.initial_c is None else float(self.initial_c)
        self._T = t0
        self._memory.reset()
        disp = self._memory.step(t0)
        s_tc, s_lv = np.random.SeedSequence(self.seed if seed is None else seed).spawn(2)
        self._tc.reset(np.random.default_rng(s_tc), t0, reference=self._amb)
        self._lv.reset(np.random.default_rng(s_lv), disp)
        return {"displacement": self._lv.read(disp, 0.0), "temperature": self._tc.read(t0, 0.0),
                "displacement_true": disp, "temperature_true": t0, "current": 0.0}

    def step(self, voltage: float, dt: float) -> dict[str, float]:
        v = voltage
        if not v >= self._lo:  # also NaN
            v = self._lo
        elif v > self._hi:
            v = self._hi
        temp = self._th.step(self._T, v, dt, self._amb)
        self._T = temp
        disp = self._memory.step(temp)
        return {"displacement": self._lv.read(disp, dt), "temperature": self._tc.read(temp, dt),
                "displacement_true": disp, "temperature_true": temp, "current": v / self._r}


def make_kp_model(K: int, input_range: tuple[float, float], a: float | None,
                  weights: np.ndarray) -> KPModel:
    model = KPModel(K=K, input_range=tuple(input_range), a=a)
    model.set_weights(weights)
    if not math.isfinite(float(np.sum(weights))):
        raise ValueError("weights must be finite")
    return model
