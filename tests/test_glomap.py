"""GLO-MAP against Table 2, numerical quadrature, exact polynomial reproduction and
hand-derived adaptive steps."""

from __future__ import annotations

import math
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import quad

from smaexp.errors import SpecError
from smaexp.models.glomap import GloMapModel, glomap_basis, glomap_basis_exact, glomap_weight

FAST = settings(max_examples=40, deadline=None)


def test_basis_degrees_0_to_3_equal_table_2():
    ex = glomap_basis_exact(3)
    assert ex[0] == (F(1),)
    assert ex[1] == (F(0), F(1))
    assert ex[2] == (F(-2, 13), F(0), F(15, 13))
    assert ex[3] == (F(0), F(-9, 19), F(0), F(28, 19))


def test_basis_higher_degrees_are_normalised_to_one_at_one():
    for n, row in enumerate(glomap_basis_exact(8)):
        assert sum(row) == 1          # phi_n(1) = 1, the rule that reproduces Table 2
        assert row[n] > 0 and len(row) == n + 1


def _w_inner(p, q):
    f = lambda x: glomap_weight(x) * np.polyval(p[::-1], x) * np.polyval(q[::-1], x)
    return quad(f, -1, 0, epsabs=1e-14, epsrel=1e-13)[0] + quad(f, 0, 1, epsabs=1e-14,
                                                                   epsrel=1e-13)[0]


def test_basis_orthogonal_under_w_by_quadrature():
    P = glomap_basis(6)
    G = np.array([[_w_inner(P[i], P[j]) for j in range(7)] for i in range(7)])
    d = np.sqrt(np.diag(G))
    C = G / np.outer(d, d)
    np.testing.assert_allclose(C, np.eye(7), atol=1e-9)


@given(st.floats(0.0, 1.0))
def test_weight_partition_of_unity(x):
    assert glomap_weight(x) + glomap_weight(1 - x) == pytest.approx(1.0, abs=1e-15)
    assert glomap_weight(x - 1.0) == pytest.approx(glomap_weight(1 - x), abs=1e-15)


def test_weight_values():
    np.testing.assert_allclose(glomap_weight([-1.5, -1, -0.5, 0, 0.5, 1, 2]),
                               [0, 0, 0.5, 1, 0.5, 0, 0], atol=1e-15)


def test_thesis_features_match_eq37():
    m = GloMapModel(n_elements=1, degree=3, input_range=(0.0, 1.0), thesis_form=True)
    x = np.array([0.0, 0.3, 0.77, 1.0])
    wl = 1 - x ** 2 * (3 - 2 * abs(x))
    wr = 1 - (x - 1) ** 2 * (3 - 2 * abs(x - 1))
    phi = [np.ones_like(x), x, (-2 + 15 * x ** 2) / 13, (-9 * x + 28 * x ** 3) / 19]
    expect = np.column_stack([wl * p for p in phi] + [wr * p for p in phi])
    np.testing.assert_allclose(m.features(x), expect, atol=1e-15)
    assert m.n_coef == 8


def test_general_features_use_each_nodes_local_coordinate():
    m = GloMapModel(n_elements=2, degree=2, input_range=(0.0, 4.0))
    X = np.array([3.0])  # element 1 (nodes at 2 and 4), local x = 0.5
    x = 0.5
    phi = lambda z: np.array([1.0, z, (-2 + 15 * z * z) / 13])
    expect = np.zeros(9)
    expect[3:6] = glomap_weight(x) * phi(x)
    expect[6:9] = glomap_weight(x - 1) * phi(x - 1)
    np.testing.assert_allclose(m.features(X)[0], expect, atol=1e-15)


@pytest.mark.parametrize("thesis, n_el", [(False, 3), (True, 1)])
def test_constant_coefficients_give_constant_output(thesis, n_el):
    m = GloMapModel(n_elements=n_el, degree=3, input_range=(-2.0, 5.0), thesis_form=thesis)
    c = np.zeros(m.n_coef)
    c[:: 4] = 2.5  # phi_0 coefficient of every node
    m.set_weights(c)
    np.testing.assert_allclose(m.predict(np.linspace(-2, 5, 101)), 2.5, atol=1e-14)


def test_general_form_reproduces_polynomials_of_its_degree():
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 3, 400)
    y = 0.3 - 1.2 * X + 0.7 * X ** 2 - 0.25 * X ** 3
    m = GloMapModel(n_elements=4, degree=3, input_range=(-1.0, 3.0)).fit(X, y)
    Xt = np.linspace(-1, 3, 77)
    np.testing.assert_allclose(m.predict(Xt), 0.3 - 1.2 * Xt + 0.7 * Xt ** 2 - 0.25 * Xt ** 3,
                               atol=1e-9)


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_smooth_function_error_falls_with_the_order_its_degree_allows(degree):
    """Fitting sin on a grid: halving the element width divides the max error by about
    2^(degree+1) (local polynomials of degree d blended by w); we allow 0.6 off the exponent
    for the pre-asymptotic range and the ends of the interval."""
    X = np.linspace(0, 2 * np.pi, 4000)
    y = np.sin(X)
    errs = []
    for ne in (8, 16, 32):
        m = GloMapModel(n_elements=ne, degree=degree, input_range=(0.0, 2 * np.pi)).fit(X, y)
        errs.append(np.max(abs(m.predict(X) - y)))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > degree + 1 - 0.6), (errs, rates)
    assert errs[-1] < 10.0 ** -(degree + 1)


def test_inputs_clipped_and_nonfinite_give_nan():
    m = GloMapModel(n_elements=2, degree=2, input_range=(0.0, 1.0))
    m.set_weights(np.arange(9.0))
    y = m.predict([-5.0, 0.0, 1.0, 7.0, np.nan])
    assert y[0] == y[1] and y[2] == y[3] and math.isnan(y[4])
    assert m.step(0.4) == m.predict([0.4])[0]


def test_partial_fit_hand_derived_step():
    # one element on [0, 1], degree 1, general form; x = 0: W = (w(0)*1, w(0)*0, w(-1)*1,
    # w(-1)*(-1)) = (1, 0, 0, 0); W.W = 1; eps = (3 - 0) / 2; C += dt*g*eps*W = 0.1*2*1.5 = 0.3
    m = GloMapModel(n_elements=1, degree=1, input_range=(0.0, 1.0))
    m.partial_fit(0.0, 3.0, dt=0.1, gain=2.0)
    np.testing.assert_allclose(m.coef_, [0.3, 0, 0, 0], atol=1e-15)
    assert m.last_error_ == 3.0
    # a matrix gain acts through Gamma W
    m2 = GloMapModel(n_elements=1, degree=1, input_range=(0.0, 1.0))
    G = np.zeros((4, 4))
    G[2, 0] = 1.0
    m2.partial_fit(0.0, 3.0, dt=0.1, gain=G)
    np.testing.assert_allclose(m2.coef_, [0, 0, 0.15, 0], atol=1e-15)


def test_adapt_equals_partial_fit_loop_and_converges():
    rng = np.random.default_rng(2)
    truth = GloMapModel(n_elements=1, degree=3, thesis_form=True).set_weights(
        rng.normal(0, 1, 8))
    X = rng.uniform(0, 1, 20000)
    Y = truth.predict(X)
    Y[5] = np.nan
    a = GloMapModel(n_elements=1, degree=3, thesis_form=True)
    b = GloMapModel(n_elements=1, degree=3, thesis_form=True)
    for x, y in zip(X[:300], Y[:300]):
        a.partial_fit(x, y, 0.01, 10.0)
    e, hist = b.adapt(X[:300], Y[:300], 0.01, 10.0, record_every=100)
    np.testing.assert_array_equal(a.coef_, b.coef_)
    np.testing.assert_array_equal(hist[-1], b.coef_)
    assert math.isnan(e[5]) and hist.shape == (3, 8)
    e2 = b.adapt(X[300:], Y[300:], 0.01, 10.0)
    assert np.sqrt(np.mean(e2[-2000:] ** 2)) < 0.1 * np.sqrt(np.nanmean(e[:300] ** 2))
    # a scalar gain and the same gain as a matrix g I agree
    c = GloMapModel(n_elements=1, degree=3, thesis_form=True)
    c.adapt(X[:300], Y[:300], 0.01, 10.0 * np.eye(8))
    np.testing.assert_allclose(c.coef_, a.coef_, rtol=1e-12, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(-1e12, 1e12)), min_size=1,
                max_size=50), st.floats(1e-4, 1.0), st.floats(0, 1e3))
def test_coefficients_stay_finite(samples, dt, gain):
    m = GloMapModel(n_elements=2, degree=3, input_range=(-1.0, 1.0))
    x = np.array([s[0] for s in samples])
    y = np.array([s[1] for s in samples])
    m.adapt(x, y, dt, gain)
    m.partial_fit(float("nan"), 1.0, dt, gain)
    assert math.isnan(m.last_error_)
    assert np.all(np.isfinite(m.coef_))


def test_online_and_offline_fit_and_errors():
    X = np.linspace(0, 1, 500)
    y = np.exp(X)
    m = GloMapModel(n_elements=1, degree=3, thesis_form=True).fit(X, y)
    assert m.fit_rms_ < 1e-3
    mo = GloMapModel(n_elements=1, degree=3, thesis_form=True).fit(
        np.tile(X, 40), np.tile(y, 40), online=True, dt=0.01, gain=10.0)
    assert mo.fit_rms_ < 0.05
    with pytest.raises(SpecError):
        GloMapModel(n_elements=0).predict([0.0])
    with pytest.raises(SpecError):
        GloMapModel(degree=-1).predict([0.0])
    with pytest.raises(SpecError):
        GloMapModel().partial_fit(0.1, 1.0, 0.01, gain=np.eye(3))
    with pytest.raises(SpecError):
        GloMapModel(coef_init=[1.0, 2.0]).predict([0.0])


def test_thesis_form_is_single_element_only():
    from smaexp.errors import SpecError
    with pytest.raises(SpecError, match="single-element"):
        GloMapModel(n_elements=2, degree=3, thesis_form=True).predict(np.array([0.3]))
