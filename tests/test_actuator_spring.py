"""PWM drive and bias spring of the simulated wire, against hand-derived oracles.

PWM: duty = (V/V_s)^2 clipped, mean power duty V_s^2 / R = V^2 / R (equal to the voltage
drive), RMS current. Spring: the displacement formula against the force balance, the implicit
step's equation at every sample, the heating branch T(xi) = H^-1(xi) + shift + K y(xi) in
closed form, no spurious reversals with a stiff spring, return-point memory.
"""

import math

import numpy as np
import pytest

from smaexp.errors import SpecError
from smaexp.plants.actuators import ActuatorParams
from smaexp.plants.sma import SimulatedWire
from smaexp.spec import loads_spec

QUIET = {"noise": 0.0, "quantization": 0.0}
G = 9.80665


def test_pwm_duty_power_current_and_channels():
    p = SimulatedWire(actuator={"kind": "pwm", "supply_v": 24.0, "max_duty": 0.2},
                      thermocouple=QUIET, lvdt=QUIET)
    assert [(c.name, c.unit, c.role) for c in p.drive_channels] == [("duty", "1", "command")]
    assert "duty" not in [c.name for c in p.channels]
    assert p.run_metadata() == {"supply_v": 24.0}
    assert p.supply_range_v == pytest.approx((0.0, 24.0 * math.sqrt(0.2)))
    r = 3.96 * 1.0  # 0.33 ohm/in x 12 in, cold
    duty = p.drive(6.0)["duty"]
    assert duty == pytest.approx((6.0 / 24.0) ** 2, rel=1e-15)
    m = p.step(6.0, 1e-3)
    assert m["current"] * 6.0 == pytest.approx(duty * 24.0 ** 2 / r, rel=1e-12)  # mean power
    assert p.drive(50.0)["duty"] == pytest.approx(0.2)    # saturated at max_duty
    assert p.drive(float("nan"))["duty"] == 0.0
    assert p.drive(-3.0)["duty"] == 0.0
    assert SimulatedWire().drive(3.0) == {} and SimulatedWire().run_metadata() == {}


def test_pwm_heats_like_the_voltage_of_equal_mean_power():
    v = SimulatedWire(thermocouple=QUIET, lvdt=QUIET)
    w = SimulatedWire(actuator={"kind": "pwm", "supply_v": 24.0}, thermocouple=QUIET, lvdt=QUIET)
    for k in range(3000):
        volts = 3.0 + 2.0 * math.sin(k * 2e-3)
        a, b = v.step(volts, 0.01), w.step(volts, 0.01)
    for key in ("temperature_true", "displacement_true", "martensite_fraction", "current"):
        assert b[key] == pytest.approx(a[key], rel=1e-12, abs=1e-12)


def test_actuator_parameters_are_checked():
    with pytest.raises(SpecError, match="supply_v"):
        ActuatorParams(kind="pwm")
    with pytest.raises(SpecError, match="max_duty"):
        ActuatorParams(kind="pwm", supply_v=24.0, max_duty=1.5)
    with pytest.raises(SpecError, match="pwm actuator"):
        ActuatorParams(kind="voltage", supply_v=24.0)
    with pytest.raises(SpecError, match="kind"):
        ActuatorParams(kind="current")
    bad = ("name: x\nduration: 1\ndt: 0.01\nreference: {kind: constant}\n"
           "plant: {kind: simulated_wire, actuator: {kind: pwm}}\n"
           "controller: {kind: open_loop_voltage}\n")
    with pytest.raises(SpecError) as err:
        loads_spec(bad, "bad.yaml")
    assert "bad.yaml:5" in str(err.value) and "supply_v" in str(err.value)


def _spring_wire(**kw):
    base = dict(spring={"rate_n_per_mm": 0.6, "preload_n": 4.0}, load_g=200.0,
                thermocouple=QUIET, lvdt=QUIET)
    base.update(kw)
    return SimulatedWire(**base)


def test_spring_displacement_is_the_force_balance():
    """y = L eps (1 - xi) - F b(xi) + F0 b(1) with F = m g + F0 + k y, solved independently."""
    p = _spring_wire()
    sp = p._spring
    L, area = 304.8, math.pi * (0.3048e-3) ** 2 / 4
    eps, em, ea = 0.055, 28e9, 83e9
    f_c = 0.2 * G + 4.0
    for xi in (0.0, 0.3, 0.77, 1.0):
        b = L * (xi / em + (1 - xi) / ea) / area
        b1 = L / em / area
        y = (L * eps * (1 - xi) - f_c * b + f_c * b1) / (1 + 0.6 * b)
        assert sp.displacement(xi) == pytest.approx(y, rel=1e-12, abs=1e-12)
        h = 1e-6
        assert sp.slope(xi) == pytest.approx((sp.displacement(xi + h) - sp.displacement(xi - h)) / (2 * h),
                                             rel=1e-6)


def test_each_step_solves_the_implicit_spring_equation_and_follows_the_closed_form_branch():
    p = _spring_wire(thermal={"latent_heat": False})
    sp, hy = p._spring, p.hysteresis
    k_sh = sp.shift_per_mm
    area = math.pi * (0.3048e-3) ** 2 / 4
    # 0.6 N/mm = 600 N/m of displacement -> 600 / A Pa/m -> 6e-4 / A MPa/mm -> / (10 MPa/C)
    assert k_sh == pytest.approx(600.0 / area * 1e-6 * 1e-3 / 10.0, rel=1e-12)  # C per mm
    a_s, a_f = (68.0 + p._shift, 78.0 + p._shift)
    shift = p._shift
    rows = []
    for k in range(9000):   # a slow heating ramp: the major heating branch
        m = p.step(math.sqrt(max(0.0, k * 0.01 - 5.0)) * 0.9, 0.01)
        rows.append((m["temperature_true"], m["martensite_fraction"], m["displacement_true"], hy.effective_c))
    T, xi, y, u = map(np.array, zip(*rows))
    # the implicit equation u = T - shift - K y, at every step
    np.testing.assert_allclose(u, T - shift - k_sh * y, atol=1e-9)
    inside = (xi > 0.02) & (xi < 0.98)
    assert inside.sum() > 100
    # T(xi) = As + (Af - As) arccos(2 xi - 1) / pi + K y on the heating branch
    t_closed = a_s + (a_f - a_s) * np.arccos(2 * xi[inside] - 1) / np.pi + k_sh * y[inside]
    np.testing.assert_allclose(T[inside], t_closed, atol=1e-7)
    # the spring widens the transformation by K times the stroke
    assert np.max(T[inside]) - np.min(T[inside]) > 0.9 * (a_f - a_s)
    assert np.all(np.diff(xi) <= 0)          # monotone heating: martensite only decreases


def test_a_stiff_spring_does_not_oscillate_and_keeps_return_point_memory():
    """Step-to-step gain of a lagged force |dxi/du| K |dy/dxi| is about 3.6 here: an explicit
    scheme would zig-zag; the implicit step moves monotonically and closes minor loops."""
    p = _spring_wire(spring={"rate_n_per_mm": 1.0, "preload_n": 2.0})
    sp = p._spring
    assert 0.5 * math.pi / 10.0 * sp.shift_per_mm * abs(sp.slope(0.5)) > 1.5
    temp, disp = [], []

    def drive(v, until):
        while True:
            m = p.step(v, 1e-3)
            temp.append(m["temperature_true"])
            disp.append(m["displacement_true"])
            if until(m):
                return

    drive(4.0, lambda m: m["martensite_fraction"] < 0.5)
    k_r = len(temp) - 1
    assert p.hysteresis.depth == 0                       # no spurious reversal while heating
    drive(0.0, lambda m: m["temperature_true"] < temp[k_r] - 12.0)
    k_low = len(temp)
    drive(4.0, lambda m: m["temperature_true"] > temp[k_r] + 2.0)
    t, y = np.array(temp), np.array(disp)
    assert np.all(np.diff(y[:k_r]) >= -1e-12)
    assert np.interp(t[k_r], t[k_low:], y[k_low:]) == pytest.approx(y[k_r], abs=0.02)
    assert p.hysteresis.depth == 0                       # both reversal points wiped out


def test_spring_with_no_rate_and_no_preload_is_the_hanging_mass():
    a = SimulatedWire(thermocouple=QUIET, lvdt=QUIET)
    b = SimulatedWire(spring={"rate_n_per_mm": 0.0, "preload_n": 0.0}, thermocouple=QUIET, lvdt=QUIET)
    for k in range(6000):
        v = 3.2 + 2.5 * math.sin(k * 1.5e-3)
        ma, mb = a.step(v, 0.005), b.step(v, 0.005)
        for key in ("temperature_true", "displacement_true", "martensite_fraction"):
            assert mb[key] == pytest.approx(ma[key], rel=1e-9, abs=1e-9)


def test_spring_load_change_moves_the_transformation():
    p = _spring_wire(faults=[{"kind": "load_change", "at": 0.5, "mass_g": 900.0}])
    shift0 = p.hysteresis.shift_c
    for _ in range(100):
        p.step(0.0, 0.01)
    area = math.pi * (0.3048e-3) ** 2 / 4
    assert p.hysteresis.shift_c - shift0 == pytest.approx(0.7 * G / area * 1e-6 / 10.0, rel=1e-9)
