"""Model files: bit-identical round trips and one-line ModelFileErrors for broken files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import smaexp
from smaexp.errors import ModelFileError
from smaexp.models.files import load_model, save_model
from smaexp.models.glomap import GloMapModel
from smaexp.models.kp import KPModel

PROV = {"source_runs": ["20240101-abc"], "input_column": "displacement",
        "output_column": "temperature", "method": "lsq", "fit_rms": 0.125}


def _kp(seed=0, K=7):
    rng = np.random.default_rng(seed)
    return KPModel(K=K, input_range=(0.1, 1.09), a=0.066, theta_init="eq28").set_weights(
        rng.normal(0, 1, (K, K)) * 10.0 ** rng.integers(-8, 8, (K, K)))


def _glo(seed=0):
    rng = np.random.default_rng(seed)
    return GloMapModel(n_elements=1, degree=4, input_range=(-2.0, 15.0),
                       thesis_form=True).set_weights(rng.normal(0, 1, 10) / 3.0)


def test_kp_round_trip_is_bit_identical(tmp_path):
    m = _kp()
    p = save_model(m, tmp_path / "kp.json", PROV)
    m2, prov = load_model(p)
    assert isinstance(m2, KPModel)
    assert (m2.K, tuple(m2.input_range), m2.a, m2.theta_init) == (7, (0.1, 1.09), 0.066, "eq28")
    np.testing.assert_array_equal(m2.theta_, m.theta_)
    u = np.random.default_rng(1).uniform(0, 1.2, 2000)
    assert np.array_equal(m2.predict(u), m.predict(u))
    for k, v in PROV.items():
        assert prov[k] == v
    assert prov["smaexp_version"] == smaexp.__version__ and prov["created"].endswith("Z")
    doc = json.loads(p.read_text())
    assert doc["format"] == "smaexp-model" and doc["version"] == 1 and doc["kind"] == "kp"
    assert len(doc["weights"]) == 7 and all(len(r) == 7 for r in doc["weights"])
    assert [f.name for f in tmp_path.iterdir()] == ["kp.json"]  # no temp file left behind


def test_glomap_round_trip_is_bit_identical(tmp_path):
    m = _glo()
    m2, _ = load_model(save_model(m, tmp_path / "g.json", PROV), expected_kind="glomap")
    assert isinstance(m2, GloMapModel) and m2.thesis_form is True
    x = np.linspace(-3, 16, 999)
    assert np.array_equal(m2.predict(x), m.predict(x))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=9,
                max_size=9))
def test_any_finite_weights_round_trip_exactly(tmp_path_factory, w):
    d = tmp_path_factory.mktemp("rt")
    m = KPModel(K=3, input_range=(0.0, 1.0)).set_weights(np.triu(np.reshape(w, (3, 3))))
    m2, _ = load_model(save_model(m, d / "m.json", {}))
    assert np.array_equal(m2.theta_, m.theta_)


def test_array_theta_init_and_overwrite(tmp_path):
    m = KPModel(K=3, theta_init=np.triu(np.ones((3, 3)))).init_weights()
    p = tmp_path / "m.json"
    save_model(m, p, {})
    save_model(_kp(K=3), p, {"method": "second"})
    m2, prov = load_model(p)
    assert prov["method"] == "second" and m2.theta_init == "eq28"


def _write(tmp_path, text, name="bad.json"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _doc(tmp_path):
    p = save_model(_kp(K=4), tmp_path / "good.json", PROV)
    return json.loads(p.read_text()), p.read_text()


def _check(err, path, key=None):
    s = str(err.value)
    assert str(path) in s and "\n" not in s
    if key is not None:
        assert err.value.key == key and key in s


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(ModelFileError) as e:
        load_model(tmp_path / "nope.json")
    _check(e, tmp_path / "nope.json")
    with pytest.raises(ModelFileError) as e:
        load_model(tmp_path)  # a directory
    _check(e, tmp_path)


def test_bad_and_truncated_json(tmp_path):
    doc, text = _doc(tmp_path)
    for bad in ["", "{not json", text[: len(text) // 2], "[1, 2]", "null"]:
        p = _write(tmp_path, bad)
        with pytest.raises(ModelFileError) as e:
            load_model(p)
        _check(e, p)


@pytest.mark.parametrize("edit, key", [
    (lambda d: d.update(format="something-else"), "format"),
    (lambda d: d.pop("format"), "format"),
    (lambda d: d.update(version=2), "version"),
    (lambda d: d.update(kind="neural"), "kind"),
    (lambda d: d.pop("kind"), "kind"),
    (lambda d: d.update(kind=3), "kind"),
    (lambda d: d.pop("weights"), "weights"),
    (lambda d: d.update(weights=[[1.0, 2.0], [0.0, 3.0]]), "weights"),
    (lambda d: d.update(weights=[[1.0, 2.0, 3.0, 4.0]] * 4), "weights"),  # not triangular
    (lambda d: d.update(weights=[[1, 2], [3]]), "weights"),
    (lambda d: d.update(weights="abc"), "weights"),
    (lambda d: d["weights"][0].__setitem__(0, None), "weights"),
    (lambda d: d.pop("hyperparameters"), "hyperparameters"),
    (lambda d: d["hyperparameters"].pop("K"), "hyperparameters.K"),
    (lambda d: d["hyperparameters"].update(K="four"), "hyperparameters.K"),
    (lambda d: d["hyperparameters"].update(input_range=[1.0]), "hyperparameters.input_range"),
    (lambda d: d["hyperparameters"].update(a=-1.0), "hyperparameters.a"),
    (lambda d: d.update(provenance=[1]), "provenance"),
])
def test_malformed_documents(tmp_path, edit, key):
    doc, _ = _doc(tmp_path)
    edit(doc)
    p = _write(tmp_path, json.dumps(doc))
    with pytest.raises(ModelFileError) as e:
        load_model(p)
    _check(e, p, key)


def test_nonfinite_weights_rejected(tmp_path):
    doc, _ = _doc(tmp_path)
    doc["weights"][0][0] = float("nan")
    p = _write(tmp_path, json.dumps(doc))  # json writes NaN
    with pytest.raises(ModelFileError) as e:
        load_model(p)
    _check(e, p, "weights")


def test_glomap_wrong_length_and_expected_kind(tmp_path):
    p = save_model(_glo(), tmp_path / "g.json", {})
    doc = json.loads(p.read_text())
    doc["weights"] = doc["weights"][:-1]
    bad = _write(tmp_path, json.dumps(doc))
    with pytest.raises(ModelFileError) as e:
        load_model(bad)
    _check(e, bad, "weights")
    with pytest.raises(ModelFileError) as e:
        load_model(p, expected_kind="kp")
    _check(e, p, "kind")
