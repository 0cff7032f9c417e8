"""Heat balance, eqs (30)-(33): coefficients from physics, exact steady state, time constant,
first-order convergence of the frozen-coefficient exponential integrator."""

import math

import pytest
from scipy.integrate import solve_ivp

from smaexp.errors import SpecError
from smaexp.plants.thermal import ThermalParams, WireParams, WireThermal

D = 0.3048e-3      # m
L = 0.3048         # m
RHO, CP = 6450.0, 837.0
H0 = 75.0


def test_physical_coefficients_by_hand():
    w = WireParams()
    area = math.pi * D * D / 4
    assert w.area_m2 == pytest.approx(area)
    assert w.surface_m2 == pytest.approx(math.pi * D * L)
    assert w.mass_kg == pytest.approx(RHO * area * L)
    assert w.resistance_ohm == pytest.approx(0.33 * 12)          # Table 1, 1 ft
    assert w.max_voltage_v == pytest.approx(1.75 * 0.33 * 12)
    th = WireThermal(w, ThermalParams())
    tau = RHO * CP * D / (4 * H0)                                  # rho c V / (h A_s)
    assert th.time_constant_s() == pytest.approx(tau)
    assert 5.0 < tau < 6.0                                         # DESIGN: 4-8 s
    a, b = th.coefficients(20.0, 20.0)
    assert a == pytest.approx(1 / tau)                             # eq (33): a = h A/(m c)
    assert b == pytest.approx(1 / (RHO * area * L * CP * 0.33 * 12))  # b = 1/(m c R)


def test_phase_dependent_resistance_and_latent_capacity():
    w = WireParams(austenite_resistance_ratio=1.15)
    assert w.resistance_at(1.0) == pytest.approx(3.96)
    assert w.resistance_at(0.0) == pytest.approx(3.96 * 1.15)
    assert w.resistance_at(0.5) == pytest.approx(3.96 * 1.075)
    th = WireThermal(w, ThermalParams(latent_heat_j_kg=24200.0))
    a0, _ = th.coefficients(70.0, 20.0)
    a1, _ = th.coefficients(70.0, 20.0, latent_slope=0.1)
    assert a1 / a0 == pytest.approx(CP / (CP + 24200.0 * 0.1))    # apparent heat capacity
    off = WireThermal(w, ThermalParams(latent_heat=False))
    assert off.coefficients(70.0, 20.0, latent_slope=0.1)[0] == pytest.approx(a0)


@pytest.mark.parametrize("dt", [1e-3, 0.05, 0.7])
def test_constant_voltage_is_exact_for_any_step(dt):
    """Constant coefficients: T(t) = Tss + (T0 - Tss) exp(-t/tau) at every sample, any dt."""
    th = WireThermal(WireParams(), ThermalParams(latent_heat=False))
    v = 2.0
    tss = 20.0 + v * v / (3.96 * H0 * math.pi * D * L)            # T_amb + V^2/(R h A_s)
    assert th.steady_state_c(v) == pytest.approx(tss, rel=1e-12)
    tau = RHO * CP * D / (4 * H0)
    temp = 20.0
    n = int(round(60 * tau / dt))
    for k in range(1, n + 1):
        temp = th.step(temp, v, dt, 20.0)
        if k == int(round(tau / dt)):
            t = k * dt
            assert temp == pytest.approx(tss + (20.0 - tss) * math.exp(-t / tau), rel=1e-10)
    assert temp == pytest.approx(tss, rel=1e-12)


def test_cools_with_predicted_time_constant():
    th = WireThermal(WireParams(), ThermalParams(ambient_c=25.0, latent_heat=False))
    tau = th.time_constant_s()
    dt = 1e-3
    temp = 45.0
    n = int(round(tau / dt))
    for _ in range(n):
        temp = th.step(temp, 0.0, dt, 25.0)
    assert (temp - 25.0) / 20.0 == pytest.approx(math.exp(-n * dt / tau), rel=1e-10)


def test_steady_state_with_temperature_dependent_convection():
    thp = ThermalParams(h_slope_w_m2k2=0.4, latent_heat=False)
    th = WireThermal(WireParams(), thp)
    v = 3.0
    tss = th.steady_state_c(v)
    # the heat balance is zero there: h(T) A (T - T_amb) = V^2 / R
    x = tss - 20.0
    assert (H0 + 0.4 * x) * math.pi * D * L * x == pytest.approx(v * v / 3.96, rel=1e-12)
    temp = 20.0
    for _ in range(4000):
        temp = th.step(temp, v, 0.02, 20.0)
    assert temp == pytest.approx(tss, rel=1e-9)


def test_first_order_convergence_with_frozen_coefficients():
    """Non-constant h and R: the error against an accurate ODE solution halves as dt halves."""
    w = WireParams(austenite_resistance_ratio=1.2)
    thp = ThermalParams(h_slope_w_m2k2=0.8, latent_heat=False)
    th = WireThermal(w, thp)
    v, t_end = 4.0, 2.0
    xi = 0.3                                  # a fixed phase mixture: R = R(xi) constant
    area_s = math.pi * D * L
    cap = RHO * math.pi * D * D / 4 * L * CP
    r = 3.96 * (0.3 + 0.7 * 1.2)

    def rhs(_t, y):
        x = y[0] - 20.0
        return [(v * v / r - (H0 + 0.8 * abs(x)) * area_s * x) / cap]

    ref = solve_ivp(rhs, (0, t_end), [20.0], method="DOP853", rtol=1e-12, atol=1e-12).y[0, -1]
    errors = []
    for dt in (0.04, 0.02, 0.01, 0.005):
        temp = 20.0
        for _ in range(int(round(t_end / dt))):
            temp = th.step(temp, v, dt, 20.0, xi=xi)
        errors.append(abs(temp - ref))
    ratios = [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]
    assert all(1.8 < q < 2.2 for q in ratios), (errors, ratios)
    assert errors[-1] < 0.05


def test_invalid_parameters_name_the_key():
    with pytest.raises(SpecError) as err:
        WireParams(diameter_mm=-0.3)
    assert err.value.key == "wire.diameter_mm"
    with pytest.raises(SpecError) as err:
        ThermalParams(h_w_m2k=0.0)
    assert err.value.key == "thermal.h_w_m2k"
    with pytest.raises(SpecError):
        ThermalParams(ambient_c=float("nan"))
