"""The assembled simulated wire: protocol, physics, seeds, saturation and every fault kind."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smaexp.errors import SpecError
from smaexp.plants.faults import Fault, parse_faults
from smaexp.plants.sma import SimulatedWire
from smaexp.protocols import Plant

D, L = 0.3048e-3, 0.3048
AREA = math.pi * D * D / 4
A_S = math.pi * D * L
R = 0.33 * 12
H0 = 75.0
MASS_KG = 6450.0 * AREA * L
CAP = MASS_KG * 837.0
TAU = CAP / (H0 * A_S)
SHIFT_500G = 0.5 * 9.80665 / AREA / 1e6 / 10.0    # sigma / (10 MPa/C), deg C
QUIET = {"noise": 0.0, "quantization": 0.0}


def v_for(temp, amb=20.0):
    """Voltage whose heat-balance steady state is ``temp`` (constant h): V^2 = R h A_s dT."""
    return math.sqrt((temp - amb) * R * H0 * A_S)


def simulate(plant, volts, dt):
    rows = [plant.step(v, dt) for v in volts]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def test_meets_plant_protocol_and_returns_python_floats():
    p = SimulatedWire()
    assert isinstance(p, Plant)
    names = [c.name for c in p.channels]
    assert names == ["displacement", "temperature", "displacement_true", "temperature_true",
                     "current", "martensite_fraction"]
    assert {c.name: c.unit for c in p.channels}["displacement"] == "mm"
    first = p.reset(seed=1)
    out = p.step(3.0, 1e-3)
    for m in (first, out):
        assert list(m) == names
        assert all(type(v) is float for v in m.values())
    assert first["temperature_true"] == 20.0 and first["displacement_true"] == 0.0
    assert first["martensite_fraction"] == 1.0


def test_voltage_is_saturated_to_the_supply():
    p = SimulatedWire()
    lo, hi = p.supply_range_v
    assert (lo, hi) == pytest.approx((0.0, 1.75 * R))
    assert p.step(50.0, 1e-3)["current"] == pytest.approx(1.75)     # Table 1 max current
    assert p.step(-5.0, 1e-3)["current"] == 0.0
    assert p.step(float("nan"), 1e-3)["current"] == 0.0
    q = SimulatedWire(supply_v=(0.0, 5.0))
    assert q.step(9.0, 1e-3)["current"] == pytest.approx(5.0 / R)


@pytest.mark.parametrize("target, xi_end", [(45.0, 1.0), (120.0, 0.0)])
def test_constant_voltage_settles_at_heat_balance(target, xi_end):
    """Below As the wire stays martensite; above Af it settles fully austenite, full stroke."""
    p = SimulatedWire(thermocouple=QUIET, lvdt=QUIET)
    v = v_for(target)
    out = simulate(p, [v] * 10000, 0.01)    # 100 s: the latent heat delays heating by seconds
    assert out["temperature_true"][-1] == pytest.approx(target, abs=1e-4)
    # the last 10 s: settled (exponential tail below the tolerance)
    assert np.ptp(out["temperature_true"][-1000:]) < 0.02
    assert out["martensite_fraction"][-1] == xi_end
    area = AREA
    f = 0.5 * 9.80665
    full = 304.8 * 0.055 + f * 304.8 / area * (1 / 28e9 - 1 / 83e9)
    assert out["displacement_true"][-1] == pytest.approx(0.0 if xi_end == 1.0 else full, abs=1e-9)
    assert np.ptp(out["displacement_true"][-1000:]) == 0.0


def _crossing(x, y, level):
    k = np.flatnonzero((y[:-1] - level) * (y[1:] - level) <= 0)[0]
    return x[k] + (x[k + 1] - x[k]) * (level - y[k]) / (y[k + 1] - y[k])


def test_heating_then_cooling_traces_the_hysteresis_loop():
    p = SimulatedWire(thermocouple=QUIET, lvdt=QUIET)
    dt = 0.01
    # slow ramp of the heat-balance target up to 115 C and down to ambient
    targets = np.concatenate([np.linspace(20.0, 115.0, 6000), np.linspace(115.0, 20.0, 6000),
                              np.full(3000, 20.0)])
    out = simulate(p, [v_for(t) for t in targets], dt)
    temp, disp = out["temperature_true"], out["displacement_true"]
    k_top = int(np.argmax(temp))
    mid = 0.5 * (disp.max() + disp.min())
    t_heat = _crossing(temp[:k_top], disp[:k_top], mid)
    t_cool = _crossing(temp[k_top:], disp[k_top:], mid)
    # (As+Af)/2 - (Ms+Mf)/2 = 73 - 47 = 26 C; both shifted alike by the load
    assert t_heat - t_cool == pytest.approx(26.0, abs=0.2)
    assert t_heat == pytest.approx(73.0 + SHIFT_500G, abs=0.2)
    assert disp[-1] == pytest.approx(0.0, abs=1e-9)      # back to the cold length


def test_a_minor_loop_closes():
    p = SimulatedWire(thermocouple=QUIET, lvdt=QUIET)
    dt = 1e-3
    temp, disp = [], []

    def drive(v, until):
        while True:
            m = p.step(v, dt)
            temp.append(m["temperature_true"])
            disp.append(m["displacement_true"])
            if until(m["temperature_true"]):
                return

    top = 73.0 + SHIFT_500G                       # mid-way up the heating branch
    drive(3.4, lambda t: t >= top)
    k_r = int(np.argmax(temp))
    drive(0.0, lambda t: t <= 55.0)               # partial cooling, below Ms
    k_low = len(temp)
    drive(3.4, lambda t: t >= top + 3.0)          # back past the reversal point
    temp, disp = np.array(temp), np.array(disp)
    t_r, y_r = temp[k_r], disp[k_r]
    assert 3.0 < y_r < 14.0                       # a genuinely partial transformation
    assert disp[k_low - 1] < y_r - 1.0            # the cooling excursion re-formed martensite
    back_t, back_y = temp[k_low:], disp[k_low:]
    y_at_r = np.interp(t_r, back_t, back_y)       # monotone heating: interp is valid
    assert y_at_r == pytest.approx(y_r, abs=0.01)
    assert p.hysteresis.depth == 0                # both reversal points wiped out


def test_first_order_convergence_against_ode_solution():
    """Latent heat, phase-dependent R and temperature-dependent h all on; constant voltage
    heats the wire monotonically, so xi = H(T) on the major heating branch and the plant
    reduces to one ODE solved accurately by scipy."""
    h1, ratio, lat = 0.5, 1.15, 24200.0
    v, t_end = 3.6, 9.0
    as_, af = 68.0 + SHIFT_500G, 78.0 + SHIFT_500G

    def H(t):
        return 1.0 if t <= as_ else 0.0 if t >= af else 0.5 * (1 + math.cos(math.pi * (t - as_) / (af - as_)))

    def dH(t):
        return 0.0 if not as_ < t < af else -0.5 * math.pi / (af - as_) * math.sin(math.pi * (t - as_) / (af - as_))

    def rhs(_t, y):
        t = y[0]
        xi = H(t)
        r = R * (xi + (1 - xi) * ratio)
        cap = CAP + MASS_KG * lat * abs(dH(t))
        return [(v * v / r - (H0 + h1 * abs(t - 20.0)) * A_S * (t - 20.0)) / cap]

    ref = solve_ivp(rhs, (0, t_end), [20.0], method="LSODA", rtol=1e-11, atol=1e-11,
                    max_step=2e-3).y[0, -1]
    assert af < ref                                # the run crosses the whole transformation
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        p = SimulatedWire(wire={"austenite_resistance_ratio": ratio},
                          thermal={"h_slope_w_m2k2": h1}, thermocouple=QUIET, lvdt=QUIET)
        n = int(round(t_end / dt))
        for _ in range(n):
            m = p.step(v, dt)
        errors.append(abs(m["temperature_true"] - ref))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.6 < q < 2.5 for q in ratios), (errors, ratios)
    assert errors[-1] < 0.05


def test_same_seed_same_signals_other_seed_other_noise():
    volts = [3.0] * 1500 + [0.0] * 1500

    def run(seed):
        p = SimulatedWire(seed=seed)
        p.reset()
        return simulate(p, volts, 1e-3)

    a, b, c = run(7), run(7), run(8)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    for k in ("displacement_true", "temperature_true", "current", "martensite_fraction"):
        np.testing.assert_array_equal(a[k], c[k])          # noise never touches the physics
    assert np.mean(a["temperature"] != c["temperature"]) > 0.5
    assert np.mean(a["displacement"] != c["displacement"]) > 0.5
    # reset(seed=None) reuses the constructor seed; reset(seed=s) overrides it
    p = SimulatedWire(seed=7)
    p.reset(seed=8)
    np.testing.assert_array_equal(simulate(p, volts, 1e-3)["temperature"], c["temperature"])


def test_sensor_noise_offset_and_quantization():
    p = SimulatedWire(thermocouple={"noise": 0.2, "offset": 0.5, "quantization": 0.1},
                      lvdt={"noise": 0.005, "quantization": 0.001})
    out = simulate(p, [0.0] * 20000, 1e-3)                # the wire sits at ambient
    e_t = out["temperature"] - out["temperature_true"]
    assert np.mean(e_t) == pytest.approx(0.5, abs=0.01)
    assert np.std(e_t) == pytest.approx(math.sqrt(0.2 ** 2 + 0.1 ** 2 / 12), rel=0.05)
    np.testing.assert_allclose(out["temperature"] / 0.1, np.round(out["temperature"] / 0.1), atol=1e-6)
    e_d = out["displacement"] - out["displacement_true"]
    assert np.std(e_d) == pytest.approx(0.005, rel=0.05)
    np.testing.assert_allclose(out["displacement"] / 0.001, np.round(out["displacement"] / 0.001), atol=1e-6)


def test_thermocouple_lag_is_first_order():
    p = SimulatedWire(thermocouple={"noise": 0.0, "lag_s": 0.5}, lvdt=QUIET,
                      thermal={"latent_heat": False})
    dt = 1e-3
    out = simulate(p, [v_for(45.0)] * 3000, dt)
    # discrete first-order filter of the true temperature, written out here
    alpha = 1 - math.exp(-dt / 0.5)
    y, expect = 20.0, []
    for t in out["temperature_true"]:
        y += alpha * (t - y)
        expect.append(y)
    np.testing.assert_allclose(out["temperature"], expect, rtol=1e-12)
    assert out["temperature"][-1] < out["temperature_true"][-1]


# -- faults -----------------------------------------------------------------------------------

DT = 1e-3


def run_faults(faults, volts=None, n=3000, **kw):
    p = SimulatedWire(faults=faults, **kw)
    first = p.reset()
    out = simulate(p, [2.5] * n if volts is None else volts, DT)
    t = DT * np.arange(1, n + 1)
    return p, first, t, out


def test_dropout_reads_nan_for_its_duration():
    _, _, t, out = run_faults([{"kind": "dropout", "at": 0.5, "duration": 0.2, "channel": "temperature"}])
    inside = (t >= 0.5 - 1e-9) & (t < 0.7 - 1e-9)
    assert np.all(np.isnan(out["temperature"][inside]))
    assert not np.any(np.isnan(out["temperature"][~inside]))
    assert not np.any(np.isnan(out["displacement"]))
    assert inside.sum() == 200


def test_stuck_sensor_holds_its_last_value():
    volts = [6.0] * 3000
    _, _, t, out = run_faults([{"kind": "stuck", "at": 1.0, "channel": "displacement"},
                               {"kind": "stuck", "at": 0.4, "duration": 0.3, "channel": "temperature"}],
                              volts=volts)
    k = int(np.flatnonzero(t >= 1.0 - 1e-9)[0])
    assert np.all(out["displacement"][k:] == out["displacement"][k - 1])
    assert np.ptp(out["displacement_true"][k:]) > 5.0             # the load kept moving
    j0, j1 = int(np.flatnonzero(t >= 0.4 - 1e-9)[0]), int(np.flatnonzero(t >= 0.7 - 1e-9)[0])
    assert np.all(out["temperature"][j0:j1] == out["temperature"][j0 - 1])
    assert out["temperature"][j1] > out["temperature"][j0 - 1] + 5  # released: reads again


def test_noise_burst_adds_noise_for_its_duration():
    _, _, t, out = run_faults([{"kind": "noise_burst", "at": 1.0, "duration": 1.0,
                                "channel": "displacement", "sigma": 0.05}],
                              volts=[0.0] * 3000, lvdt={"noise": 0.005, "quantization": 0.0})
    e = out["displacement"] - out["displacement_true"]
    inside = (t >= 1.0 - 1e-9) & (t < 2.0 - 1e-9)
    assert np.std(e[inside]) == pytest.approx(math.hypot(0.005, 0.05), rel=0.08)
    assert np.std(e[~inside]) == pytest.approx(0.005, rel=0.08)


def test_open_thermocouple_reads_the_rail():
    _, _, t, out = run_faults([{"kind": "open_thermocouple", "at": 0.3}])
    k = int(np.flatnonzero(t >= 0.3 - 1e-9)[0])
    assert np.all(out["temperature"][k:] == 1250.0)
    assert np.all(out["temperature"][:k] < 100.0)
    _, _, _, out = run_faults([{"kind": "open_thermocouple", "at": 0.0, "reading_c": 999.0}], n=10)
    assert np.all(out["temperature"] == 999.0)


def test_wire_break_stops_current_and_drops_the_load():
    volts = [6.0] * 3000
    _, _, t, out = run_faults([{"kind": "wire_break", "at": 2.0, "stop_mm": -12.0}], volts=volts,
                              thermal={"latent_heat": False})
    k = int(np.flatnonzero(t >= 2.0 - 1e-9)[0])
    assert np.all(out["current"][:k] > 1.0) and np.all(out["current"][k:] == 0.0)
    assert np.all(out["displacement_true"][k:] == -12.0)
    assert np.all(out["displacement_true"][:k] >= 0.0)
    temp = out["temperature_true"]
    assert np.all(np.diff(temp[k:]) < 0)                     # cools from the break on
    # and with the thermal time constant (no latent heat, constant h): exact exponential
    n = len(temp) - k
    expect = 20.0 + (temp[k - 1] - 20.0) * math.exp(-n * DT / TAU)
    assert temp[-1] == pytest.approx(expect, rel=1e-9)


def test_ambient_step_moves_the_equilibrium():
    p, _, t, out = run_faults([{"kind": "ambient_step", "at": 0.5, "ambient_c": 40.0}],
                              volts=[0.0] * 6000, n=6000)
    temp = out["temperature_true"]
    k = int(np.flatnonzero(t >= 0.5 - 1e-9)[0])
    assert np.all(temp[:k] == 20.0)
    n = len(temp) - k                                         # steps run at the new ambient
    assert temp[-1] == pytest.approx(40.0 - 20.0 * math.exp(-n * DT / TAU), rel=1e-10)
    assert p.ambient_c == 40.0


def test_load_change_shifts_transformation_and_stretches_the_wire():
    p, _, t, out = run_faults([{"kind": "load_change", "at": 0.5, "mass_g": 1000.0}],
                              volts=[0.0] * 1000, n=1000)
    k = int(np.flatnonzero(t >= 0.5 - 1e-9)[0])
    f_extra = 0.5 * 9.80665
    stretch = f_extra * 304.8 / (AREA * 28e9)                 # F L / (A E_M), cold wire
    assert np.all(out["displacement_true"][:k] == 0.0)
    assert out["displacement_true"][-1] == pytest.approx(-stretch, rel=1e-9)
    as_, af, ms, mf = p.hysteresis.thresholds()
    assert as_ == pytest.approx(68.0 + 2 * SHIFT_500G)
    assert mf == pytest.approx(42.0 + 2 * SHIFT_500G)
    assert p.mass_g == 1000.0


def test_load_increase_while_hot_forms_stress_induced_martensite():
    p = SimulatedWire(thermocouple=QUIET, lvdt=QUIET, faults=[
        {"kind": "load_change", "at": 30.0, "mass_g": 1200.0}])
    # settle just above Ms (500 g: Ms = 58.7 C) after a full heating: austenite, full stroke
    heat = [6.0] * 2000
    hold = [v_for(60.0)] * 28000
    out = simulate(p, heat + hold + [v_for(60.0)] * 2000, 1e-3)
    k = 30000 - 1                                             # the sample at t = 30 s
    assert out["martensite_fraction"][k - 1] == 0.0
    # 1200 g raises Ms by 7 * 6.72 / 5 = 9.4 C: 60 C is now inside the cooling branch
    assert out["martensite_fraction"][-1] > 0.3
    assert out["displacement_true"][-1] < out["displacement_true"][k - 1] - 3.0


def test_fault_at_zero_acts_on_the_reset_reading():
    p = SimulatedWire(faults=[Fault(kind="dropout", at=0.0, duration=0.01, channel="displacement")])
    first = p.reset()
    assert math.isnan(first["displacement"]) and not math.isnan(first["temperature"])
    out = simulate(p, [0.0] * 20, DT)
    assert np.isnan(out["displacement"][:9]).all() and not np.isnan(out["displacement"][10:]).any()


def test_fault_specs_are_validated():
    with pytest.raises(SpecError, match="unknown fault kind"):
        parse_faults([{"kind": "gremlin", "at": 1.0}])
    with pytest.raises(SpecError, match="needs 'channel'") as err:
        parse_faults([{"kind": "dropout", "at": 1.0, "duration": 1.0}])
    assert err.value.key == "faults[0].channel"
    with pytest.raises(SpecError, match="takes no 'mass_g'"):
        parse_faults([{"kind": "wire_break", "at": 1.0, "mass_g": 3.0}])
    with pytest.raises(SpecError, match="unknown fault parameter"):
        parse_faults([{"kind": "wire_break", "at": 1.0, "when": 3.0}])
    with pytest.raises(SpecError):
        Fault(kind="stuck", at=-1.0, channel="temperature")
    with pytest.raises(SpecError):
        Fault(kind="stuck", at=1.0, channel="pressure")


def test_bad_parameters_raise_spec_errors_with_keys():
    with pytest.raises(SpecError) as err:
        SimulatedWire(wire={"diameter_mm": -1.0})
    assert err.value.key == "wire.diameter_mm"
    with pytest.raises(SpecError) as err:
        SimulatedWire(thermal={"bogus": 1.0})
    assert err.value.key == "thermal"
    with pytest.raises(SpecError):
        SimulatedWire(supply_v=(5.0, 1.0))
    with pytest.raises(SpecError):
        SimulatedWire(load_g=-3.0)
    with pytest.raises(ValueError):
        SimulatedWire().step(1.0, 0.0)


def test_sensor_noise_is_the_generator_stream_across_blocks():
    from smaexp.plants.sensors import BLOCK, NoisySensor, SensorParams
    s = NoisySensor(SensorParams(noise=0.5, offset=1.0))
    s.reset(np.random.default_rng(5), 0.0)
    n = 2 * BLOCK + 123
    got = np.array([s.read(3.0, 1e-3) for _ in range(n)])
    np.testing.assert_allclose(got, 3.0 + 1.0 + 0.5 * np.random.default_rng(5).standard_normal(n), rtol=1e-15)


def test_copies_and_pickles_continue_identically():
    import copy
    import pickle
    p = SimulatedWire(faults=[{"kind": "wire_break", "at": 1.0}])
    simulate(p, [3.0] * 700, DT)
    q, r = pickle.loads(pickle.dumps(p)), copy.deepcopy(p)
    a, b, c = (simulate(x, [3.0] * 600, DT) for x in (p, q, r))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        np.testing.assert_array_equal(a[k], c[k])


def test_plant_temperature_matches_the_thermal_model():
    """The plant inlines WireThermal.step for speed: both must give the same temperatures."""
    from smaexp.plants.thermal import ThermalParams, WireParams, WireThermal
    wire = {"austenite_resistance_ratio": 1.1}
    thermal = {"h_slope_w_m2k2": 0.3, "latent_heat": False}
    p = SimulatedWire(wire=wire, thermal=thermal, thermocouple=QUIET, lvdt=QUIET)
    th = WireThermal(WireParams(**wire), ThermalParams(**thermal))
    volts = [4.0] * 4000 + [1.0] * 4000
    temp, xi = 20.0, 1.0
    for v in volts:
        m = p.step(v, 2e-3)
        temp = th.step(temp, v, 2e-3, 20.0, xi=xi)
        xi = m["martensite_fraction"]
        assert m["temperature_true"] == pytest.approx(temp, rel=1e-13)
