"""The thermal state x' = (P - x)/tau of a drive (smaexp.models.thermal_input) and its model files.

Oracles: the step response of a first-order lag, x(t) = P (1 - exp(-t / tau)), written out by
hand at uneven sample times; the state as a convex combination of the drive samples (it stays
between their min and max); the one-sample loop (`step`) against the trajectory
(`transform`); save/load bit for bit.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smaexp.errors import ModelFileError, SpecError
from smaexp.models.files import load_model, save_model
from smaexp.models.glomap import GloMapModel
from smaexp.models.kp import KPModel
from smaexp.models.thermal_input import FirstOrderLag, ThermalInputModel


def test_step_response_is_the_exponential_at_uneven_sample_times():
    t = np.array([0.0, 0.1, 0.35, 0.4, 1.9, 5.0])
    u = np.full(t.size, 0.2)
    x = FirstOrderLag(tau_s=1.5, power="linear").transform(u, t=t)
    # x[k] has seen the drive held over [t0, t_k): 0.2 (1 - exp(-t_k / 1.5)), x[0] = 0
    np.testing.assert_allclose(x, 0.2 * (1.0 - np.exp(-t / 1.5)), rtol=1e-13, atol=1e-16)
    # a voltage heats as its square; scale multiplies the power
    xv = FirstOrderLag(tau_s=1.5, power="square", scale=0.5).transform(np.full(t.size, 3.0), t=t)
    np.testing.assert_allclose(xv, 0.5 * 9.0 * (1.0 - np.exp(-t / 1.5)), rtol=1e-13)
    # x0="first": the wire in steady state with the first sample stays there
    xf = FirstOrderLag(tau_s=1.5, x0="first").transform(u, t=t)
    np.testing.assert_allclose(xf, 0.2, rtol=1e-15)


def test_the_drive_at_t_k_acts_from_t_k_on():
    """A step at sample 3: x[3] has not seen it yet, x[4] has seen one step of it."""
    u = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    x = FirstOrderLag(tau_s=2.0).transform(u, dt=0.5)
    assert list(x[:4]) == [0.0, 0.0, 0.0, 0.0]
    assert x[4] == pytest.approx(1.0 - math.exp(-0.25), rel=1e-14)
    assert x[5] == pytest.approx(1.0 - math.exp(-0.5), rel=1e-14)


def test_a_missing_drive_sample_is_held():
    u = np.array([np.nan, 0.4, np.nan, np.nan, 0.4])
    x = FirstOrderLag(tau_s=1.0).transform(u, dt=0.1)
    ref = FirstOrderLag(tau_s=1.0).transform(np.array([0.0, 0.4, 0.4, 0.4, 0.4]), dt=0.1)
    np.testing.assert_array_equal(x, ref)


@settings(max_examples=40, deadline=None)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=2, max_size=60), tau=st.floats(0.01, 100.0),
       dt=st.floats(0.001, 1.0))
def test_the_state_is_a_convex_combination_of_the_drive_and_step_equals_transform(u, tau, dt):
    u = np.array(u)
    lag = FirstOrderLag(tau_s=tau, x0="first")
    x = lag.transform(u, dt=dt)
    assert np.all(x >= u.min() - 1e-12) and np.all(x <= u.max() + 1e-12)
    lag.reset()
    looped = [lag.step(v, dt) for v in u]
    np.testing.assert_allclose(looped, x, rtol=1e-12, atol=1e-15)


def test_bad_parameters_are_spec_errors():
    for kw, key in (({"tau_s": 0.0}, "tau_s"), ({"tau_s": 1.0, "power": "cube"}, "power"),
                    ({"tau_s": 1.0, "x0": "hot"}, "x0"), ({"tau_s": 1.0, "scale": -1}, "scale")):
        with pytest.raises(SpecError) as e:
            FirstOrderLag(**kw)
        assert e.value.key == key
    with pytest.raises(SpecError, match="strictly increasing"):
        FirstOrderLag(1.0).transform([0.0, 1.0], t=[0.0, 0.0])


def _thermal_kp():
    kp = KPModel(K=6, input_range=(-0.05, 0.2))
    theta = np.triu(np.full((6, 6), 1.5))
    theta[0, 0] = -0.3
    kp.set_weights(theta)
    return ThermalInputModel(kp, FirstOrderLag(tau_s=4.0), dt_s=0.01)


def test_model_files_round_trip_bit_for_bit_and_keep_their_kind(tmp_path):
    u = 0.1 + 0.1 * np.sin(np.linspace(0, 20, 800))
    for m in (_thermal_kp(),
              ThermalInputModel(GloMapModel(n_elements=2, degree=2, input_range=(0, 0.2)).set_weights(
                  np.arange(9) * 0.1), FirstOrderLag(2.0, power="square", scale=1 / 55), dt_s=0.02)):
        path = save_model(m, tmp_path / f"{m.kind}.json", {"source_runs": ["r1"]})
        doc = json.loads(path.read_text())
        assert doc["kind"] == m.kind and doc["input_transform"]["kind"] == "first_order_lag"
        back, prov = load_model(path, expected_kind=m.kind)
        assert isinstance(back, ThermalInputModel) and prov["source_runs"] == ["r1"]
        assert back.tau_s == m.tau_s and back.dt_s == m.dt_s and back.lag.power == m.lag.power
        np.testing.assert_array_equal(back.predict(u), m.predict(u))
        # the one-sample loop gives the trajectory
        back.reset()
        np.testing.assert_allclose([back.step(v) for v in u], m.predict(u), rtol=1e-12, atol=1e-12)
    # a consumer that wants a plain KP model gets a clear error, not a model missing its lag
    with pytest.raises(ModelFileError, match="expected a 'kp' model, got 'thermal_kp'"):
        load_model(tmp_path / "thermal_kp.json", expected_kind="kp")


def test_a_corrupt_transform_names_its_key(tmp_path):
    path = save_model(_thermal_kp(), tmp_path / "m.json")
    doc = json.loads(path.read_text())
    doc["input_transform"]["tau_s"] = -2
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError) as e:
        load_model(path)
    assert e.value.key == "input_transform.tau_s" and str(path) in str(e.value)
    del doc["input_transform"]
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="input_transform"):
        load_model(path)
