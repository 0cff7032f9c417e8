"""Heat balance of the SMA wire, eqs (30)-(33), with coefficients from physical parameters.

Lumped wire (uniform temperature T), heated by Joule power and cooled by natural convection::

    m c_eff dT/dt = -h(T) A_s (T - T_amb) + V^2 / R(xi)              eqs (30)-(32)

that is eq (33), dTbar/dt = -a Tbar + b u, with Tbar = T - T_amb, u = V^2,
a = h A_s / (m c_eff) and b = 1 / (m c_eff R). Here m = rho (pi d^2 / 4) L is the wire mass,
A_s = pi d L its lateral surface (the end faces are negligible), so the cooling time constant
is tau = m c / (h A_s) = rho c d / (4 h): about 5.5 s for the 0.012 in wire at h = 75 W/(m^2 K),
inside DESIGN section 6's 4-8 s and near Table 1's 8 s off time.

Options beyond the thesis's constant-coefficient model (the thesis notes that h, c and R depend
on temperature and phase, Ch. V-B):

- temperature-dependent convection, h(T) = h0 + h1 |T - T_amb|: natural convection grows with
  the temperature difference that drives the buoyant flow (laminar correlations give
  h ~ dT^(1/4); the linear rise is its simplest fit over a working range). h1 = 0 by default.
- phase-dependent resistance, R(xi) = R_M (xi + (1 - xi) r_A), r_A = R_A / R_M; martensite and
  austenite resistivities differ by roughly 10-20 %. Table 1's 0.33 ohm/in is taken as the cold
  (martensite) value. r_A = 1 (off) by default.
- latent heat of transformation L (about 24.2 kJ/kg, on by default), absorbed while martensite
  turns to austenite on heating and released on cooling: m L d xi/dt = m L (d xi/dT) dT/dt
  enters as an apparent heat capacity c_eff = c + L |d xi / dT| along the curve being followed
  (the slope comes from the hysteresis model, ``MartensiteHysteresis.slope``). Scaling the
  heat capacity keeps the sign of dT/dt, so the latent heat can slow a transformation down but
  never reverses the temperature within a step (no spurious minor loops).

Integration (``WireThermal.step``): exponential integrator. Over one step of length dt with the
voltage held (zero-order hold) and the coefficients frozen at the start of the step, the linear
ODE is solved exactly::

    T_inf = T_amb + V^2 / (R h A_s)          (frozen-coefficient steady state)
    T(t + dt) = T_inf + (T(t) - T_inf) exp(-a dt)

With constant coefficients (h1 = 0, r_A = 1, outside the transformation zone) this is exact for
any dt: no step-size error at all, the wire settles exactly at T_amb + V^2/(R h A_s) and cools
with exactly tau. Otherwise freezing the coefficients makes the scheme first-order in dt
(the error halves as dt halves), and unconditionally stable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smaexp.errors import SpecError


def _check_positive(section: str, obj, names: tuple[str, ...], allow_zero: bool = False) -> None:
    for name in names:
        v = getattr(obj, name)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        ok = ok and (v >= 0 if allow_zero else v > 0)
        if not ok:
            expected = "a finite number >= 0" if allow_zero else "a finite number > 0"
            raise SpecError(f"expected {expected}, got {v!r}", key=f"{section}.{name}")


@dataclass(frozen=True)
class WireParams:
    """Geometry, material and electrical properties of the wire (SI, except mm lengths).

    Defaults: the thesis rig, a 1 ft Flexinol wire of 0.012 in diameter (Ch. V-A, Table 1), with
    Dynalloy's material data (DESIGN section 6).
    """

    diameter_mm: float = 0.3048           # Table 1 / Ch. V-A: 0.012 in
    length_mm: float = 304.8              # Ch. V-A: 1 ft
    density_kg_m3: float = 6450.0         # Dynalloy Flexinol data
    specific_heat_j_kgk: float = 837.0    # Dynalloy Flexinol data
    resistance_ohm_per_mm: float = 0.33 / 25.4   # Table 1: 0.33 ohm/in -> 3.96 ohm for 1 ft
    austenite_resistance_ratio: float = 1.0       # [1] R_A / R_M; 1 = phase-independent
    max_current_a: float = 1.75           # Table 1: 1750 mA for the 0.012 in wire

    def __post_init__(self):
        _check_positive("wire", self, ("diameter_mm", "length_mm", "density_kg_m3",
                                       "specific_heat_j_kgk", "resistance_ohm_per_mm",
                                       "austenite_resistance_ratio", "max_current_a"))

    @property
    def area_m2(self) -> float:
        """Cross-section (m^2)."""
        d = self.diameter_mm * 1e-3
        return math.pi * d * d / 4.0

    @property
    def surface_m2(self) -> float:
        """Lateral surface pi d L (m^2), the convective area A_s."""
        return math.pi * self.diameter_mm * 1e-3 * self.length_mm * 1e-3

    @property
    def mass_kg(self) -> float:
        return self.density_kg_m3 * self.area_m2 * self.length_mm * 1e-3

    @property
    def heat_capacity_j_k(self) -> float:
        """Sensible heat capacity m c (J/K)."""
        return self.mass_kg * self.specific_heat_j_kgk

    @property
    def resistance_ohm(self) -> float:
        """Cold (martensite) resistance R_M of the whole wire (ohm)."""
        return self.resistance_ohm_per_mm * self.length_mm

    def resistance_at(self, xi: float) -> float:
        """R(xi) = R_M (xi + (1 - xi) R_A/R_M), ohm; xi the martensite fraction in [0, 1]."""
        return self.resistance_ohm * (xi + (1.0 - xi) * self.austenite_resistance_ratio)

    @property
    def max_voltage_v(self) -> float:
        """Voltage that drives Table 1's maximum current through the cold wire (V)."""
        return self.max_current_a * self.resistance_ohm


@dataclass(frozen=True)
class ThermalParams:
    """Surroundings and heat-transfer options.

    ``h_w_m2k`` default 75 W/(m^2 K): natural convection on a thin wire (DESIGN 6: 50-100),
    chosen so that tau = rho c d / (4 h) is about 5.5 s for the default wire.
    """

    ambient_c: float = 20.0             # ambient (room) temperature
    h_w_m2k: float = 75.0          # convection coefficient; tau about 5.5 s for the 0.012 in wire
    h_slope_w_m2k2: float = 0.0    # h(T) = h + h_slope |T - T_amb|; 0 = constant h
    latent_heat: bool = True            # include the latent heat of transformation
    latent_heat_j_kg: float = 24200.0   # Dynalloy: about 24.2 kJ/kg

    def __post_init__(self):
        if not (isinstance(self.ambient_c, (int, float)) and math.isfinite(self.ambient_c)
                and -100.0 < self.ambient_c < 300.0):
            raise SpecError(f"expected an ambient temperature in (-100, 300) C, got {self.ambient_c!r}",
                            key="thermal.ambient_c")
        _check_positive("thermal", self, ("h_w_m2k",))
        _check_positive("thermal", self, ("h_slope_w_m2k2", "latent_heat_j_kg"), allow_zero=True)
        if not isinstance(self.latent_heat, bool):
            raise SpecError(f"expected true or false, got {self.latent_heat!r}", key="thermal.latent_heat")


class WireThermal:
    """The wire's heat balance, eqs (30)-(33); stateless (the plant holds T, xi and ambient).

    Units: temperatures deg C, voltage V, time s, power W.
    """

    def __init__(self, wire: WireParams = WireParams(), thermal: ThermalParams = ThermalParams()):
        self.wire = wire
        self.thermal = thermal
        self.heat_capacity_j_k = wire.heat_capacity_j_k
        self.surface_m2 = wire.surface_m2
        self.latent_j_k = (wire.mass_kg * thermal.latent_heat_j_kg) if thermal.latent_heat else 0.0

    def convection_w_m2k(self, temperature_c: float, ambient_c: float) -> float:
        """h(T) = h0 + h1 |T - T_amb| (W/(m^2 K))."""
        th = self.thermal
        return th.h_w_m2k + th.h_slope_w_m2k2 * abs(temperature_c - ambient_c)

    def coefficients(self, temperature_c: float, ambient_c: float, xi: float = 1.0,
                     latent_slope: float = 0.0) -> tuple[float, float]:
        """Eq (33) coefficients (a in 1/s, b in K/(V^2 s)) at the given state.

        ``latent_slope`` is |d xi / dT| (1/K) along the curve being followed.
        """
        cap = self.heat_capacity_j_k + self.latent_j_k * latent_slope
        h = self.convection_w_m2k(temperature_c, ambient_c)
        return h * self.surface_m2 / cap, 1.0 / (cap * self.wire.resistance_at(xi))

    def time_constant_s(self, temperature_c: float | None = None, ambient_c: float | None = None) -> float:
        """Cooling time constant m c / (h A_s) (s), outside the transformation zone."""
        amb = self.thermal.ambient_c if ambient_c is None else ambient_c
        t = amb if temperature_c is None else temperature_c
        return self.heat_capacity_j_k / (self.convection_w_m2k(t, amb) * self.surface_m2)

    def steady_state_c(self, voltage_v: float, xi: float = 1.0, ambient_c: float | None = None) -> float:
        """Temperature (deg C) where the heat balance is zero at constant voltage and phase.

        Constant h: T_amb + V^2/(R h A_s). With h1 > 0 the balance h0 x + h1 x^2 = P / A_s
        (x = T - T_amb >= 0) has the positive root x = (sqrt(h0^2 + 4 h1 P/A_s) - h0) / (2 h1).
        """
        amb = self.thermal.ambient_c if ambient_c is None else ambient_c
        q = voltage_v * voltage_v / self.wire.resistance_at(xi) / self.surface_m2
        h0 = self.thermal.h_w_m2k
        h1 = self.thermal.h_slope_w_m2k2
        if h1 == 0.0:
            return amb + q / h0
        return amb + (math.sqrt(h0 * h0 + 4.0 * h1 * q) - h0) / (2.0 * h1)

    def step(self, temperature_c: float, voltage_v: float, dt: float, ambient_c: float,
             xi: float = 1.0, latent_slope: float = 0.0) -> float:
        """Temperature after ``dt`` seconds at constant ``voltage_v`` (exponential integrator).

        Exact solution of eq (33) over the step with the coefficients frozen at its start.
        """
        cap = self.heat_capacity_j_k + self.latent_j_k * latent_slope
        ha = (self.thermal.h_w_m2k + self.thermal.h_slope_w_m2k2 * abs(temperature_c - ambient_c)) \
            * self.surface_m2
        t_inf = ambient_c + voltage_v * voltage_v / (self.wire.resistance_at(xi) * ha)
        return t_inf + (temperature_c - t_inf) * math.exp(-ha / cap * dt)
