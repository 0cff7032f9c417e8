"""The sensor model (smaexp.plants.sensors): the junction's lag and coupling, the amplifier's
gain error and offset, noise and quantization, against hand-derived values; the defaults bit
for bit the plain model's readings."""

import math

import numpy as np
import pytest

from smaexp.errors import SpecError
from smaexp.plants.sensors import BLOCK, LVDT, THERMOCOUPLE, NoisySensor, SensorParams
from smaexp.plants.sma import SimulatedWire


def quiet(**kw) -> NoisySensor:
    return NoisySensor(SensorParams(noise=0.0, **kw))


def reads(sensor, xs, dt):
    return np.array([sensor.read(x, dt) for x in xs])


def test_steady_state_is_ambient_plus_coupled_excess_scaled_by_the_gain():
    """Held wire temperature x: the junction settles at r + g (x - r); the AD595 reading is
    (1 + eps) of that plus the offset (hand-derived: 20 + 0.4 * 60 = 44, * 1.01 + 0.5)."""
    s = quiet(lag_s=0.5, coupling=0.4, gain_error=0.01, offset=0.5)
    s.reset(np.random.default_rng(0), 20.0, reference=20.0)
    y = reads(s, [80.0] * 20000, 1e-3)          # 20 s = 40 tau
    assert y[-1] == pytest.approx(44.0 * 1.01 + 0.5, abs=1e-9)
    assert s.params.steady_state(80.0, 20.0) == pytest.approx(44.0 * 1.01 + 0.5, rel=1e-15)
    # at rest on a wire at ambient the junction reads the ambient, whatever its coupling
    s.reset(np.random.default_rng(0), 20.0, reference=20.0)
    assert reads(s, [20.0] * 10, 1e-3)[-1] == pytest.approx(20.0 * 1.01 + 0.5, rel=1e-15)


@pytest.mark.parametrize("dt", [1e-3, 0.037, 0.5])
def test_step_response_is_the_exact_first_order_solution(dt):
    """After a step of the held input the element follows s(t) = s_inf + (s0 - s_inf) e^(-t/tau)
    at every sample, for any dt (the discretisation is exact for a held input)."""
    tau, g, r = 1.3, 0.6, 25.0
    s = quiet(lag_s=tau, coupling=g)
    s.reset(np.random.default_rng(0), 25.0, reference=r)        # at rest: s0 = r
    n = int(round(6.0 / dt))
    y = reads(s, [95.0] * n, dt)
    t = dt * np.arange(1, n + 1)
    s_inf = r + g * (95.0 - r)
    expect = s_inf + (25.0 - s_inf) * np.exp(-t / tau)
    np.testing.assert_allclose(y, expect, rtol=1e-12, atol=1e-10)
    # the time constant: 1 - 1/e of the step at t = tau
    k = int(round(tau / dt))
    if abs(k * dt - tau) < 1e-12:
        assert (y[k - 1] - 25.0) / (s_inf - 25.0) == pytest.approx(1 - math.exp(-1), rel=1e-12)


def test_one_long_step_equals_many_short_ones():
    """Exactness for a held input: one step of 2 s and 2000 steps of 1 ms end in the same state."""
    a, b = quiet(lag_s=0.8, coupling=0.5), quiet(lag_s=0.8, coupling=0.5)
    for s in (a, b):
        s.reset(np.random.default_rng(0), 30.0, reference=20.0)
    ya = a.read(70.0, 2.0)
    yb = reads(b, [70.0] * 2000, 1e-3)[-1]
    assert ya == pytest.approx(yb, rel=1e-12)
    s_inf = 20.0 + 0.5 * 50.0
    s0 = 20.0 + 0.5 * 10.0                        # reset puts the junction at its steady state
    assert ya == pytest.approx(s_inf + (s0 - s_inf) * math.exp(-2.0 / 0.8), rel=1e-14)


def test_no_lag_with_coupling_is_instantaneous_and_reset_starts_at_steady_state():
    s = quiet(coupling=0.25)
    s.reset(np.random.default_rng(0), 60.0, reference=20.0)
    assert s.element == pytest.approx(30.0)
    assert s.read(100.0, 1e-3) == pytest.approx(40.0)
    s.set_reference(30.0)                         # an ambient step
    assert s.read(100.0, 1e-3) == pytest.approx(47.5)


def _old_read(params, rng, x0, xs, dt):
    """The sensor model before the junction and amplifier terms, written out here:
    lag y += (1 - e^(-dt/tau)) (x - y), then x + offset + sigma z, rounded to the step."""
    z = rng.standard_normal(len(xs) + BLOCK).tolist()
    y, out = x0, []
    alpha = 1.0 - math.exp(-dt / params.lag_s) if params.lag_s > 0 else 1.0
    for i, x in enumerate(xs):
        if params.lag_s > 0:
            y += alpha * (x - y)
            x = y
        v = x + params.offset + params.noise * z[i]
        if params.quantization > 0:
            v = params.quantization * math.floor(v / params.quantization + 0.5)
        out.append(v)
    return np.array(out)


@pytest.mark.parametrize("params", [THERMOCOUPLE, LVDT,
                                    SensorParams(noise=0.3, offset=-2.5, quantization=0.1, lag_s=0.7),
                                    SensorParams(noise=0.0, offset=1.0, lag_s=2.0)])
def test_defaults_are_bit_for_bit_the_plain_model(params):
    """coupling 1 and gain_error 0 take exactly the plain model's float operations."""
    xs = (40.0 + 30.0 * np.sin(np.linspace(0, 20, 3 * BLOCK))).tolist()
    s = NoisySensor(params)
    s.reset(np.random.default_rng(11), 20.0, reference=20.0)
    got = reads(s, xs, 1e-3)
    np.testing.assert_array_equal(got, _old_read(params, np.random.default_rng(11), 20.0, xs, 1e-3))


def test_plant_default_thermocouple_readings_are_unchanged():
    """The simulated wire with the default sensors: the reading equals the plain model applied
    to the wire's true temperature, bit for bit (the plant passes the ambient as reference)."""
    p = SimulatedWire(seed=4)
    p.reset()
    rows = [p.step(v, 1e-3) for v in [4.0] * 3000 + [0.0] * 3000]
    true = [r["temperature_true"] for r in rows]
    rng = np.random.default_rng(np.random.SeedSequence(4).spawn(2)[0])
    expect = _old_read(THERMOCOUPLE, rng, 20.0, [20.0] + true, 1e-3)[1:]
    np.testing.assert_array_equal([r["temperature"] for r in rows], expect)


def test_plant_junction_reads_low_and_follows_an_ambient_step():
    tc = {"noise": 0.0, "lag_s": 0.5, "coupling": 0.5}
    p = SimulatedWire(thermocouple=tc, lvdt={"noise": 0.0}, thermal={"latent_heat": False},
                      faults=[{"kind": "ambient_step", "at": 30.0, "ambient_c": 30.0}])
    first = p.reset()
    assert first["temperature"] == pytest.approx(20.0)        # at rest: reads the ambient
    rows = [p.step(0.0, 1e-2) for _ in range(9000)]           # 90 s at 0 V
    m = rows[-1]                                              # wire and junction at the new ambient
    assert m["temperature_true"] == pytest.approx(30.0, abs=1e-3)
    assert m["temperature"] == pytest.approx(30.0, abs=1e-3)
    q = SimulatedWire(thermocouple=tc, lvdt={"noise": 0.0}, thermal={"latent_heat": False})
    q.reset()
    for _ in range(8000):                         # 80 s: wire and junction settled
        m = q.step(2.0, 1e-2)
    assert m["temperature"] == pytest.approx(20.0 + 0.5 * (m["temperature_true"] - 20.0), abs=1e-4)


@pytest.mark.parametrize("key, value", [("coupling", 0.0), ("coupling", 1.5), ("gain_error", -1.0),
                                        ("coupling", True), ("lag_s", -1.0)])
def test_bad_sensor_parameters_name_their_key(key, value):
    with pytest.raises(SpecError) as err:
        SimulatedWire(thermocouple={"noise": 0.1, key: value})
    assert err.value.key == f"thermocouple.{key}"


def test_spec_section_mirrors_the_new_fields(tmp_path):
    from smaexp.spec import load_spec
    f = tmp_path / "s.yaml"
    f.write_text("name: s\nduration: 1\ndt: 0.01\nreference: {kind: constant, value: 40}\n"
                 "plant: {kind: simulated_wire, thermocouple: {coupling: 0.5, gain_error: 0.01, lag_s: 2}}\n"
                 "controller: {kind: pid_temperature, kp: 0.5}\n")
    spec = load_spec(f).spec
    assert spec.plant.thermocouple.coupling == 0.5
    assert spec.plant.thermocouple.noise == THERMOCOUPLE.noise     # defaults kept beside
    assert spec.plant.lvdt.coupling == 1.0
