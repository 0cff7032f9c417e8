"""The KP memory's zero columns skipped (smaexp.models._kp_columns.zero_columns, the compiled
loop's adaptive steps in smaexp.compiled._loop_kp) against the full passes: every output, every
kappa and every weight bit for bit (signed zeros included), on random histories that stay
below the grid's top, jump above it, repeat, reverse and fall below its bottom, with weights
and bounds that forbid the skip (-0, inf) now and then and the kept column count dropped as a
block's start and the loop's other branches drop it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("numba")

import smaexp.compiled.executor  # noqa: E402,F401 (first: it flushes a cache of the loop older than its sources)
from smaexp.compiled._loop_kp import (_adapt_one, _adapt_probe, _kp_probe, _zero_columns,  # noqa: E402
                                      kc_reset)
from smaexp.models._kernels import _kp_adapt_one, _kp_advance, _project, kp_advance_cols  # noqa: E402
from smaexp.models._kp_columns import row_span, zero_columns  # noqa: E402


def bits(x):
    return np.asarray(x, dtype=np.float64).view(np.int64)


def same(a, b):
    return np.array_equal(bits(a), bits(b))


def test_row_span_by_hand():
    # K = 10: row 0 has groups of four at 0-3, 4-7 and the remainder 8, 9
    assert tuple(int(x) for x in row_span(0, 10, 10)) == (0, 8, 8, 10)
    assert tuple(int(x) for x in row_span(0, 10, 6)) == (0, 8, 8, 6)   # 4-7 still reaches 4, 5
    assert tuple(int(x) for x in row_span(0, 10, 3)) == (0, 8, 4, 3)   # only 0-3
    assert tuple(int(x) for x in row_span(5, 10, 6)) == (5, 9, 9, 6)   # 5-8; remainder 9 skipped
    assert tuple(int(x) for x in row_span(7, 10, 6)) == (7, 7, 7, 6)   # a row past J: nothing
    assert tuple(int(x) for x in row_span(3, 10, 0)) == (3, 7, 3, 0)


def test_zero_columns_by_hand():
    K = 6
    kappa, theta = np.zeros((K, K)), np.triu(np.ones((K, K)))
    lo, hi = np.zeros((K, K)), np.full((K, K), 1e300)
    assert zero_columns(kappa, theta, lo, hi, 0.5) == 0
    kappa[1, 3] = 0.25
    assert zero_columns(kappa, theta, lo, hi, 0.5) == 4
    kappa[1, 3], kappa[2, 2] = 0.0, -0.0   # -0 is not a zero the steps keep (max(-0, +0) = -0)
    assert zero_columns(kappa, theta, lo, hi, 0.5) == 3
    kappa[2, 2] = 0.0
    kappa[0, 1] = 1.0
    theta[4, 5] = -0.0                      # theta + g * 0 would make it +0
    assert zero_columns(kappa, theta, lo, hi, 0.5) == K
    theta[4, 5] = np.inf                    # inf * 0 is NaN
    assert zero_columns(kappa, theta, lo, hi, 0.5) == K
    theta[4, 5] = 1.0
    lo[3, 3] = -0.0                         # a projection could make a weight -0
    assert zero_columns(kappa, theta, lo, hi, 0.5) == K
    lo[3, 3] = 0.0
    assert zero_columns(kappa, theta, lo, hi, 0.5) == 2
    assert zero_columns(kappa, theta, lo, hi, np.inf) == K   # a ridge could be NaN
    assert zero_columns(kappa, theta, lo, hi, 0.0) == K


def _case(seed, K, n):
    """A memory whose grid the inputs mostly stay below, weights with zeros of both signs."""
    rng = np.random.default_rng(seed)
    grid = np.sort(rng.uniform(-1.0, 20.0, K)) if rng.random() < 0.8 else rng.uniform(-1, 20, K)
    inv_a = float(10.0 ** rng.uniform(-1, 1))
    theta = np.triu(rng.standard_normal((K, K)) * 10.0 ** rng.uniform(-2, 2, (K, K)))
    theta[rng.random((K, K)) < 0.1] = 0.0
    if rng.random() < 0.3:
        theta[rng.integers(K), rng.integers(K)] = -0.0
    lo = np.full((K, K), -1e300) if rng.random() < 0.5 else np.triu(np.zeros((K, K)))
    if rng.random() < 0.2:
        lo[rng.integers(K), rng.integers(K)] = -0.0
    hi = np.full((K, K), 1e300)
    top = rng.uniform(grid.min(), grid.max())
    u = np.clip(np.cumsum(rng.normal(0.0, 0.3, n)) + 0.5 * top, None, top)
    u[rng.random(n) < 0.03] = rng.uniform(-3.0, 25.0)          # jumps past the grid either way
    rep = rng.random(n) < 0.1
    u[1:][rep[1:]] = u[:-1][rep[1:]]                              # exact repeats
    u[rng.random(n) < 0.02] = -0.0
    y = 30.0 + rng.normal(0.0, 5.0, n)
    y[rng.random(n) < 0.02] = np.nan
    r = u + rng.normal(0.0, 0.5, n)
    r[rng.random(n) < 0.02] = np.nan
    u[rng.random(n) < 0.01] = np.nan
    return grid, inv_a, theta, lo, hi, u, y, r, rng


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 13))
def test_the_advance_with_zero_columns_is_the_full_advance(seed, K):
    grid, inv_a, theta, lo, hi, u, _, _, rng = _case(seed, K, 300)
    k_full, k_cols = np.zeros((K, K)), np.zeros((K, K))
    s_full, s_cols = np.array([-np.inf]), np.array([-np.inf])
    rv1, rv2 = np.empty(K), np.empty(K)
    J = zero_columns(k_cols, theta, lo, hi, inv_a)
    for x in u:
        if not np.isfinite(x):
            continue
        if rng.random() < 0.05:
            J = zero_columns(k_cols, theta, lo, hi, inv_a)   # a new block
        y1, q1 = _kp_advance(k_full, theta, grid, inv_a, s_full, x, rv1)
        y2, q2, J = kp_advance_cols(k_cols, theta, grid, inv_a, s_cols, x, rv2, J)
        assert same(y1, y2) and same(q1, q2) and same(k_full, k_cols) and same(s_full, s_cols)
        assert not k_cols[:, J:].any()   # the columns it skipped are zero


def _adapt_runs(seed, K, n, probe):
    grid, inv_a, theta, lo, hi, u, y, r, rng = _case(seed, K, n)
    _project(theta, lo, hi)
    th1, th2 = theta.copy(), theta.copy()
    k1, k2 = np.zeros((K, K)), np.zeros((K, K))
    s1, s2 = np.array([-np.inf]), np.array([-np.inf])
    rv1, rv2 = np.empty(K), np.empty(K)
    kc = np.zeros(2 * K + 2)
    dtg = float(10.0 ** rng.uniform(-3, 0))
    skipped = 0
    for i in range(n):
        if rng.random() < 0.03:
            kc_reset(kc)                       # a block's start
        if rng.random() < 0.03:
            kc[2 * K + 1] = 0.0                # a step of another branch (outside the window)
        e1 = _kp_adapt_one(k1, th1, grid, inv_a, s1, u[i], y[i], dtg, lo, hi, rv1)
        if probe:
            c1 = _kp_probe(k1, th1, grid, inv_a, s1[0], r[i], rv1)
            e2, c2 = _adapt_probe(k2, th2, grid, inv_a, s2, u[i], y[i], dtg, lo, hi, rv2, r[i], kc)
            assert same(c1, c2), i
        else:
            e2 = _adapt_one(k2, th2, grid, inv_a, s2, u[i], y[i], dtg, lo, hi, rv2, kc)
        assert same(e1, e2), i
        assert same(k1, k2) and same(th1, th2) and same(s1, s2), i
        if kc[2 * K + 1] > 0.0:
            J = int(kc[2 * K + 1]) - 1
            assert not k2[:, J:].any()
            skipped += K - J
    return skipped


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 13), st.booleans())
def test_the_adaptive_steps_with_zero_columns_are_the_full_steps(seed, K, probe):
    _adapt_runs(seed, K, 300, probe)


@pytest.mark.parametrize("probe", [False, True])
def test_the_zero_columns_are_skipped_where_the_input_stays_low(probe):
    """Not vacuous: on these histories the steps do skip columns."""
    assert sum(_adapt_runs(seed, 10, 300, probe) for seed in range(20)) > 1000


def test_the_kept_count_is_found_again_after_a_reset():
    K = 4
    kc = np.zeros(2 * K + 2)
    kid = np.zeros((K, K))
    kid[0, :2] = 1.0
    theta, lo, hi = np.ones((K, K)), np.zeros((K, K)), np.ones((K, K))
    assert _zero_columns(kc, kid, theta, lo, hi, 1.0) == 2
    kc[2 * K + 1] = 4.0  # kept: J = 3
    assert _zero_columns(kc, kid, theta, lo, hi, 1.0) == 3
    kc_reset(kc)
    assert kc[2 * K] == 0.0 and kc[2 * K + 1] == 0.0
    assert _zero_columns(kc, kid, theta, lo, hi, 1.0) == 2
    one = np.ones(1)   # another controller's placeholder
    kc_reset(one)
    assert one[0] == 0.0


@pytest.mark.parametrize("where", ["theta", "lower"])
def test_a_negative_zero_weight_or_bound_past_the_inputs_keeps_the_full_steps(where):
    """theta + g * 0 turns a -0 weight into +0 (g > 0): a skipped column would keep -0."""
    K = 8
    grid, inv_a = np.linspace(0.0, 14.0, K), 0.5
    theta = np.triu(np.full((K, K), 2.0))
    lo, hi = np.triu(np.zeros((K, K))), np.full((K, K), 1e300)
    if where == "theta":
        theta[1, K - 1] = -0.0
    else:
        lo[1, K - 1] = -0.0
        theta[1, K - 1] = -1.0   # projected onto the bound: -0
    _project(theta, lo, hi)
    th1, th2 = theta.copy(), theta.copy()
    k1, k2, s1, s2 = np.zeros((K, K)), np.zeros((K, K)), np.array([-np.inf]), np.array([-np.inf])
    rv1, rv2, kc = np.empty(K), np.empty(K), np.zeros(2 * K + 2)
    for x in (1.0, 3.0, 2.5, 4.0, 3.5):   # low inputs, targets above the model: g > 0
        e1 = _kp_adapt_one(k1, th1, grid, inv_a, s1, x, 100.0, 0.1, lo, hi, rv1)
        e2 = _adapt_one(k2, th2, grid, inv_a, s2, x, 100.0, 0.1, lo, hi, rv2, kc)
        assert same(e1, e2) and same(k1, k2)
    assert bits(th1[1, K - 1]) == bits(0.0)   # the full step made it +0
    assert same(th1, th2)
