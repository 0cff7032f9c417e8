"""The KP-hysteresis wire: heat balance + a KP model with given weights."""

import numpy as np
import pytest

from smaexp.models.kp import KPModel
from smaexp.plants.kp_wire import KPWire, make_kp_model, transformation_weights
from smaexp.plants.sensors import SensorParams
from smaexp.spec import loads_spec
from smaexp.build import build
from tests.conftest import SMALL_SPEC

QUIET = SensorParams(noise=0.0)


def _plant(**kw):
    w = transformation_weights(17, (20.0, 100.0), stroke_mm=16.7)
    return KPWire(model=make_kp_model(17, (20.0, 100.0), None, w), thermocouple=QUIET, lvdt=QUIET, **kw)


def test_default_weights_are_upper_triangular_and_sum_to_the_stroke():
    w = transformation_weights(17, (20.0, 100.0), stroke_mm=16.7)
    assert np.allclose(np.tril(w, -1), 0.0)
    assert w.sum() == pytest.approx(16.7)
    assert (w >= 0).all()


def test_full_heating_gives_the_stroke_and_cooling_returns_to_zero():
    p = _plant()
    m = p.reset()
    assert m["displacement_true"] == pytest.approx(0.0, abs=1e-9)
    for _ in range(40000):  # 40 s at 1 ms, 3 V: far above Af
        m = p.step(3.0, 1e-3)
    assert m["temperature_true"] > 100
    assert m["displacement_true"] == pytest.approx(16.7, rel=1e-6)
    for _ in range(60000):
        m = p.step(0.0, 1e-3)
    assert m["temperature_true"] < 30
    assert m["displacement_true"] == pytest.approx(0.0, abs=1e-6)


def test_loop_width_follows_the_transformation_temperatures():
    """Half stroke is reached near (As+Af)/2 on heating and (Ms+Mf)/2 on cooling."""
    p = _plant()
    p.reset()
    up = down = None
    for _ in range(40000):
        m = p.step(3.0, 1e-3)
        if up is None and m["displacement_true"] >= 16.7 / 2:
            up = m["temperature_true"]
    for _ in range(60000):
        m = p.step(0.0, 1e-3)
        if down is None and m["displacement_true"] <= 16.7 / 2:
            down = m["temperature_true"]
    assert up == pytest.approx(73.0, abs=3.0)
    assert down == pytest.approx(47.0, abs=3.0)


def test_displacement_is_the_kp_output_of_the_temperature_history():
    p = _plant()
    p.reset()
    temps, disps = [p._T], []
    rng = np.random.default_rng(1)
    for v in rng.uniform(0, 4, 3000):
        m = p.step(float(v), 5e-3)
        temps.append(m["temperature_true"])
        disps.append(m["displacement_true"])
    ref = KPModel(K=17, input_range=(20.0, 100.0))
    ref.set_weights(transformation_weights(17, (20.0, 100.0), stroke_mm=16.7))
    assert np.allclose(ref.predict(np.array(temps))[1:], disps, atol=1e-12)


def test_spec_section_with_explicit_weights_and_errors():
    text = SMALL_SPEC.replace("plant: {kind: simulated_wire}",
                              "plant: {kind: kp_wire, K: 3, input_range_c: [20, 80], "
                              "weights: [[1, 2, 3], [0, 4, 5], [0, 0, 6]]}")
    b = build(loads_spec(text))
    assert isinstance(b.plant, KPWire)
    assert np.array_equal(b.plant.model.theta_, np.triu([[1, 2, 3], [0, 4, 5], [0, 0, 6]]))
    from smaexp.errors import SpecError
    with pytest.raises(SpecError, match="3 x 3"):
        loads_spec(text.replace("[0, 0, 6]]", "]"))
