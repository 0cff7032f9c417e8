"""KP model against independent oracles: a pure-Python operator loop, hand-derived values and
the invariants of Preisach-type operators (wiping-out, rate independence, bounds, monotonicity).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from smaexp.errors import SpecError
from smaexp.models.kp import (
    KPModel,
    eq28_weights,
    eq29_bounds,
    kp_bounds,
    nonnegative_bounds,
    thesis_ch4_plant,
    thesis_ch4_plant_weights,
    thesis_eq27_input,
)

FAST = settings(max_examples=40, deadline=None)
unit = st.floats(min_value=-0.3, max_value=1.3, allow_nan=False)
seqs = st.lists(unit, min_size=1, max_size=40)


def reference_kp(u_seq, theta, K, lo, hi, a):
    """Straight transcription of eqs. (14), (16), (17) with DESIGN.md section 5's conventions:
    one operator at a time, dictionary state, no vectorisation."""
    s = [lo + k * (hi - lo) / (K - 1) for k in range(K)]

    def r(x):
        return min(max(x / a, 0.0), 1.0)

    kap = {(i, j): 0.0 for i in range(K) for j in range(i, K)}
    prev = None
    out = []
    for u in u_seq:
        for (i, j), k in kap.items():
            if prev is None or u > prev:
                kap[(i, j)] = max(k, r(u - s[j]))
            elif u < prev:
                kap[(i, j)] = min(k, r(u - s[i]))
        prev = u
        out.append(sum(theta[i][j] * k for (i, j), k in kap.items()))
    return out


def random_model(rng, K=6, lo=0.0, hi=1.0, a=None, positive=False):
    th = rng.uniform(0 if positive else -1, 1, (K, K))
    return KPModel(K=K, input_range=(lo, hi), a=a).set_weights(th)


# -- operator semantics -------------------------------------------------------------------------

def test_matches_pure_python_reference_on_random_inputs():
    rng = np.random.default_rng(1)
    for K, lo, hi, a in [(2, 0.0, 1.0, None), (5, -1.0, 2.0, 0.3), (9, 20.0, 70.0, 5.0)]:
        m = random_model(rng, K, lo, hi, a)
        u = rng.uniform(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo), 300)
        u[50:60] = u[49]  # equal samples
        ref = reference_kp(u, m.theta_, K, lo, hi, m.a_)
        np.testing.assert_allclose(m.predict(u), ref, rtol=0, atol=1e-12)


@FAST
@given(seqs, st.integers(2, 7), st.integers(0, 2**32 - 1))
def test_matches_reference_property(u, K, seed):
    m = random_model(np.random.default_rng(seed), K)
    ref = reference_kp(u, m.theta_, K, 0.0, 1.0, m.a_)
    np.testing.assert_allclose(m.predict(u), ref, rtol=0, atol=1e-12)


def test_hand_derived_values():
    # K=2 on [0, 1]: s = (0, 1), default a = 1 (eq. 43); operators (0,0), (0,1), (1,1).
    m = KPModel(K=2, input_range=(0.0, 1.0)).set_weights([[1.0, 10.0], [0.0, 100.0]])
    assert m.a_ == 1.0
    # 0.5 rising: k00 = r(0.5) = .5, k01 = r(-.5) = 0, k11 = 0 -> 0.5
    # 1.5 rising: k00 = 1, k01 = r(0.5) = .5, k11 = .5 -> 1 + 5 + 50 = 56
    # 0.25 falling: k00 = min(1, r(.25)) = .25, k01 = min(.5, r(.25)) = .25, k11 = min(.5, r(-.75)) = 0
    #   -> .25 + 2.5 = 2.75
    # 0.25 equal: unchanged
    np.testing.assert_allclose(m.predict([0.5, 1.5, 0.25, 0.25]), [0.5, 56.0, 2.75, 2.75],
                               rtol=0, atol=1e-15)
    assert m.n_operators == 3


def test_first_sample_counts_as_rising_from_zero_memory():
    m = KPModel(K=3, input_range=(0.0, 1.0), a=0.5).set_weights(np.triu(np.ones((3, 3))))
    # first sample 1.0 from the all-zero memory: kappa_ij = r(1 - s_j) = r(1, .5, 0)/0.5 -> 1, 1, 0
    assert m.step(1.0) == pytest.approx(1 + 1 + 0 + 1 + 0 + 0)
    np.testing.assert_array_equal(m.kappa_, [[1, 1, 0], [0, 1, 0], [0, 0, 0]])


def test_grid_and_default_ridge_width():
    m = KPModel(K=5, input_range=(0.0, 1.8))
    m.reset()
    np.testing.assert_allclose(m.grid_, [0, 0.45, 0.9, 1.35, 1.8])
    assert m.a_ == pytest.approx(1.8 / 4)  # eq. (43)


# -- invariants ---------------------------------------------------------------------------------

@FAST
@given(seqs, st.floats(1.35, 3.0), st.floats(-2.0, -0.35), st.integers(0, 2**32 - 1))
def test_wiping_out_by_new_global_extrema(u, top, bottom, seed):
    """A new maximum above every earlier input erases the whole history; a following new
    minimum below everything then leaves the same state as the history [top, bottom]."""
    m = random_model(np.random.default_rng(seed), 6)
    a = m.new_memory()
    b = m.new_memory()
    for x in u + [top, bottom]:
        a.step(x)
    for x in [top, bottom]:
        b.step(x)
    np.testing.assert_array_equal(a.kappa, b.kappa)
    assert a.output() == b.output()


@FAST
@given(seqs, st.data(), st.integers(0, 2**32 - 1))
def test_wiping_out_of_minor_loops(u, data, seed):
    """After a rise to M and a fall to m < M, any excursion inside [m, M] followed by a rise to
    M2 >= M leaves the same memory as going straight from m to M2 (the minor loop is wiped
    out: only alternating dominant extrema are stored)."""
    M = max(u) + data.draw(st.floats(0.01, 0.5))
    m_ = data.draw(st.floats(-0.5, M - 0.01))
    inner = data.draw(st.lists(st.floats(m_, M), max_size=20))
    M2 = M + data.draw(st.floats(0.0, 0.5))
    model = random_model(np.random.default_rng(seed), 6)
    a = model.new_memory()
    b = model.new_memory()
    for x in u + [M, m_] + inner + [M2]:
        a.step(x)
    for x in u + [M, m_, M2]:
        b.step(x)
    np.testing.assert_array_equal(a.kappa, b.kappa)


@FAST
@given(seqs, st.data(), st.integers(0, 2**32 - 1))
def test_rate_independence(u, data, seed):
    """Only the sequence of input values matters, not their timing: inserting repeats of a
    sample, or values strictly between two consecutive samples (inside a monotone step), or
    values below the first sample before it (the initial memory is a history below the grid),
    leaves the output at the original samples exactly unchanged."""
    m = random_model(np.random.default_rng(seed), 5)
    base = m.predict(u)
    longer, keep = [], []
    pre = data.draw(st.lists(st.floats(-1.0, 1.0), max_size=4))
    pre = sorted(p for p in pre if p < u[0])  # rising run below u[0]
    longer += pre
    for k, x in enumerate(u):
        if k > 0:
            lo_, hi_ = sorted((u[k - 1], x))
            n_between = data.draw(st.integers(0, 3))
            mids = [lo_ + (hi_ - lo_) * data.draw(st.floats(0.001, 0.999))
                    for _ in range(n_between)] if hi_ > lo_ else []
            mids = [v for v in mids if lo_ < v < hi_]
            mids.sort(reverse=x < u[k - 1])  # keep the step monotone
            longer += mids
        reps = data.draw(st.integers(1, 3))
        keep.append(len(longer))
        longer += [x] * reps
    out = m.predict(longer)
    np.testing.assert_array_equal(out[keep], base)


@FAST
@given(seqs, st.integers(2, 8), st.integers(0, 2**32 - 1))
def test_output_between_sums_of_negative_and_positive_weights(u, K, seed):
    m = random_model(np.random.default_rng(seed), K)
    y = m.predict(u)
    th = m.theta_
    assert np.all(y >= th[th < 0].sum() - 1e-12)
    assert np.all(y <= th[th > 0].sum() + 1e-12)


@FAST
@given(seqs, st.integers(2, 8), st.integers(0, 2**32 - 1))
def test_monotone_response_with_nonnegative_weights(u, K, seed):
    """theta >= 0: every rising step gives a non-decreasing output, every falling step a
    non-increasing one; so a monotone input gives a monotone output."""
    m = random_model(np.random.default_rng(seed), K, positive=True)
    y = m.predict(u)
    du, dy = np.diff(u), np.diff(y)
    assert np.all(dy[du > 0] >= 0)
    assert np.all(dy[du < 0] <= 0)
    assert np.all(dy[du == 0] == 0)
    ys = m.predict(sorted(u))
    assert np.all(np.diff(ys) >= 0)


def test_nonfinite_input_keeps_memory_and_gives_nan():
    rng = np.random.default_rng(3)
    m = random_model(rng, 5)
    u = rng.uniform(0, 1, 50)
    with_gaps = np.insert(u, [10, 20, 20], [np.nan, np.inf, -np.inf])
    y = m.predict(with_gaps)
    assert np.isnan(y[[10, 21, 22]]).all()
    np.testing.assert_array_equal(y[np.isfinite(with_gaps)], m.predict(u))
    mem = m.new_memory()
    mem.step(0.5)
    k = mem.kappa
    assert math.isnan(mem.step(float("nan")))
    np.testing.assert_array_equal(mem.kappa, k)
    assert mem.last_input == 0.5


# -- memories ------------------------------------------------------------------------------------

def test_step_memories_and_predict_agree_and_share_weights():
    rng = np.random.default_rng(4)
    m = random_model(rng, 8)
    u = rng.uniform(-0.1, 1.1, 100)
    expect = m.predict(u)
    got = [m.step(x) for x in u]
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-13)
    # predict does not disturb the model's own memory
    k_before = m.kappa_
    m.predict(rng.uniform(0, 1, 20))
    np.testing.assert_array_equal(m.kappa_, k_before)
    m.reset()
    assert not m.kappa_.any()
    # two memories share theta_: an update through one is seen by the other
    a, b = m.new_memory(), m.new_memory()
    a.step(0.7)
    b.step(0.7)
    before = b.output()
    for _ in range(20):
        a.adapt_step(0.7, before + 1.0, dt=0.1, gamma=5.0)
    assert b.output() > before + 0.5
    assert b.step(0.7) == pytest.approx(b.output())
    # independent memories: a's history does not touch b's kappa
    a.step(0.1)
    assert not np.array_equal(a.kappa, b.kappa)


# -- adaptive law --------------------------------------------------------------------------------

def test_partial_fit_hand_derived_step():
    # K=2 on [0,1], a=1: u=0.5 -> kappa = (k00, k01, k11) = (0.5, 0, 0), theta = 0, y = 2:
    # e = 2, m^2 = 1 + 0.25, theta00 += dt*gamma*e*k00/m^2 = 0.1*1*2*0.5/1.25 = 0.08
    m = KPModel(K=2, input_range=(0.0, 1.0))
    m.partial_fit(0.5, 2.0, dt=0.1, gamma=1.0)
    assert m.last_error_ == 2.0
    np.testing.assert_allclose(m.theta_, [[0.08, 0.0], [0.0, 0.0]], rtol=0, atol=1e-15)
    # projection: an upper bound of 0.05 on theta00 clips it
    m2 = KPModel(K=2, input_range=(0.0, 1.0)).partial_fit(0.5, 2.0, 0.1, 1.0, upper=0.05)
    assert m2.theta_[0, 0] == 0.05


def test_adapt_equals_partial_fit_loop_and_records_history():
    rng = np.random.default_rng(5)
    u = rng.uniform(0, 1, 200)
    y = np.sin(5 * u) + rng.normal(0, 0.01, 200)
    y[17] = np.nan
    lo, hi = eq29_bounds(6)
    a = KPModel(K=6, theta_init="eq28")
    b = KPModel(K=6, theta_init="eq28")
    errs = []
    for x, t in zip(u, y):
        a.partial_fit(x, t, 0.01, 3.0, lo, hi)
        errs.append(a.last_error_)
    e, hist = b.adapt(u, y, 0.01, 3.0, lo, hi, record_every=50)
    np.testing.assert_array_equal(e, errs)
    np.testing.assert_array_equal(a.theta_, b.theta_)
    np.testing.assert_array_equal(a.kappa_, b.kappa_)
    assert hist.shape == (4, 6, 6)
    np.testing.assert_array_equal(hist[-1], b.theta_)
    assert math.isnan(e[17])


def _assert_within(th, lower, upper, K):
    assert np.all(np.isfinite(th))
    if lower is None:
        return
    iu = np.triu_indices(K)
    assert np.all(th[iu] >= np.broadcast_to(lower, (K, K))[iu])
    assert np.all(th[iu] <= np.broadcast_to(upper, (K, K))[iu])


@pytest.mark.parametrize("init, rule", [("eq28", "nonnegative"), (None, "eq29")])
def test_adapt_equals_partial_fit_loop_from_weights_outside_the_bounds(init, rule):
    """Initial weights outside the bounds (eq. 28 under theta >= 0; zeros under eq. 29's
    off-diagonal <= -0.01) are projected first on both paths, and the paths agree."""
    rng = np.random.default_rng(11)
    u = np.cumsum(rng.normal(0, 0.05, 400)) % 1.0
    y = 3 * u + rng.normal(0, 0.01, 400)
    lo, hi = kp_bounds(7, rule)
    a = KPModel(K=7, theta_init=init)
    b = KPModel(K=7, theta_init=init)
    for x, t in zip(u, y):
        a.partial_fit(x, t, 1e-2, 5.0, lo, hi)
    b.adapt(u, y, 1e-2, 5.0, lo, hi)
    np.testing.assert_allclose(a.theta_, b.theta_, rtol=0, atol=1e-12)
    _assert_within(b.theta_, lo, hi, 7)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(-1e9, 1e9)), min_size=1, max_size=60),
       st.floats(1e-4, 1.0), st.floats(0.0, 1e3), st.sampled_from(["eq29", "nonnegative", "box",
                                                                   "none"]))
def test_adaptive_weights_stay_finite_and_within_bounds(samples, dt, gamma, rule):
    K = 4
    if rule == "box":
        lower, upper = -2.0, 3.0
    elif rule == "none":
        lower = upper = None
    else:
        lower, upper = kp_bounds(K, rule)
    m = KPModel(K=K, input_range=(-1.0, 1.0), theta_init="eq28")
    u = np.array([s[0] for s in samples])
    y = np.array([s[1] for s in samples])
    m.adapt(u, y, dt, gamma, lower, upper)
    _assert_within(m.theta_, lower, upper, K)  # right after adapt, before partial_fit projects
    for x, t in samples[:10]:
        m.partial_fit(x, t, dt, gamma, lower, upper)
    th = m.theta_
    assert np.all(np.isfinite(th))
    iu = np.triu_indices(K)
    if lower is not None:
        lo = np.broadcast_to(lower, (K, K))[iu]
        hi = np.broadcast_to(upper, (K, K))[iu]
        assert np.all(th[iu] >= lo) and np.all(th[iu] <= hi)
    assert not np.tril(th, -1).any()


def test_nonfinite_samples_skip_the_update():
    m = KPModel(K=3, theta_init="eq28")
    th0 = m.init_weights().theta_.copy()
    m.partial_fit(0.5, float("nan"), 0.1, 10.0)
    assert math.isnan(m.last_error_)
    np.testing.assert_array_equal(m.theta_, th0)
    m.partial_fit(float("inf"), 1.0, 0.1, 10.0)
    np.testing.assert_array_equal(m.theta_, th0)
    assert m.memory_.last_input == 0.5  # finite u with NaN y still advanced the memory


def test_bound_helpers():
    lo, hi = eq29_bounds(4)
    assert np.all(np.diag(lo) == 0) and np.all(np.isinf(np.diag(hi)))
    iu = np.triu_indices(4, 1)
    assert np.all(hi[iu] == -0.01) and np.all(np.isinf(lo[iu]))
    lo, hi = nonnegative_bounds(4)
    assert np.all(lo == 0) and np.all(np.isinf(hi[np.triu_indices(4)]))
    with pytest.raises(SpecError):
        kp_bounds(4, "nope")


def test_eq28_index_mapping():
    th = eq28_weights(16)
    # thesis (1-based, alpha index i >= beta index j): off-diagonal -0.8 + 0.01 i, diagonal
    # 12 - 0.3 i.  Ours: row = beta index - 1, column = alpha index - 1.
    assert th[0, 0] == pytest.approx(12 - 0.3 * 1)
    assert th[15, 15] == pytest.approx(12 - 0.3 * 16)
    assert th[0, 1] == pytest.approx(-0.8 + 0.01 * 2)   # alpha index 2, beta index 1
    assert th[3, 9] == pytest.approx(-0.8 + 0.01 * 10)
    assert th[9, 3] == 0.0
    lo, hi = eq29_bounds(16)
    iu = np.triu_indices(16)
    assert np.all(th[iu] >= lo[iu]) and np.all(th[iu] <= hi[iu])


def test_bad_hyperparameters_raise_spec_errors():
    for kw, key in [(dict(K=1), "K"), (dict(K=2.5), "K"), (dict(input_range=(1, 1)), "input_range"),
                    (dict(a=0.0), "a"), (dict(theta_init="eq99"), "theta_init"),
                    (dict(K=3, theta_init=np.zeros((2, 2))), "theta_init")]:
        with pytest.raises(SpecError) as ei:
            KPModel(**kw).predict([0.0])
        assert ei.value.key == key


# -- offline fit ---------------------------------------------------------------------------------

def _exciting_input(rng, n_turns=300, lo=0.0, hi=1.0, per=12):
    """Piecewise-linear input through random extrema: persistently exciting for every operator."""
    ext = rng.uniform(lo - 0.05, hi + 0.05, n_turns)
    return np.concatenate([np.linspace(ext[k], ext[k + 1], per, endpoint=False)
                           for k in range(n_turns - 1)])


def test_offline_fit_recovers_known_weights():
    rng = np.random.default_rng(6)
    K = 7
    truth = np.triu(rng.uniform(-1, 1, (K, K)))
    u = _exciting_input(rng)
    y = KPModel(K=K).set_weights(truth).predict(u)
    m = KPModel(K=K).fit(u, y)
    np.testing.assert_allclose(m.theta_, truth, rtol=0, atol=1e-6)
    assert m.fit_rms_ < 1e-9
    # bounded fit with the truth strictly inside the bounds recovers it as well
    lower, upper = -1.5, 1.5
    mb = KPModel(K=K).fit(u, y, bounds=(lower, upper))
    np.testing.assert_allclose(mb.theta_, truth, rtol=0, atol=1e-6)
    # active bounds are respected
    mc = KPModel(K=K).fit(u, y, bounds="nonnegative")
    assert mc.theta_.min() >= 0 and mc.fit_rms_ > 1e-3
    # Tikhonov regularisation shrinks the weights
    mr = KPModel(K=K).fit(u, y, ridge=100.0)
    assert np.linalg.norm(mr.theta_) < np.linalg.norm(truth)


def test_regressors_reproduce_predict():
    rng = np.random.default_rng(7)
    m = random_model(rng, 6)
    u = rng.uniform(0, 1, 100)
    R = m.regressors(u)
    np.testing.assert_allclose(R @ m.theta_[np.triu_indices(6)], m.predict(u), atol=1e-12)


# -- the thesis's Ch. IV-E case ------------------------------------------------------------------

DT = 1e-3


def test_ch4_plant_has_fig2a_loop_in_inverse_range():
    t = np.arange(0, 30, DT)
    u = thesis_eq27_input(t)
    plant = thesis_ch4_plant()
    assert plant.K == 20 and plant.n_operators == 210 and plant.a_ == 5.0
    th = thesis_ch4_plant_weights()
    iu = np.triu_indices(20)
    assert (th[iu][1:] > 0).all()  # every hysteresis weight positive (theta_00 is the offset)
    y = plant.predict(u)
    assert 0.09 <= y.min() <= 0.11 and 1.08 <= y.max() <= 1.10
    # counter-clockwise loop (Fig. 2(a)): at equal input the output while heating is below the
    # output while cooling, for one period in steady state
    seg = slice(int(20 / DT), int(30 / DT))
    du = np.gradient(u[seg])
    ur, yr = u[seg][du > 0], y[seg][du > 0]
    uf, yf = u[seg][du < 0], y[seg][du < 0]
    mid = 45.0
    rising = yr[np.argmin(abs(ur - mid))]
    falling = yf[np.argmin(abs(uf - mid))]
    assert rising < falling


def test_ch4_online_law_reduces_identification_error():
    t = np.arange(0, 30, DT)
    u = thesis_eq27_input(t)
    y = thesis_ch4_plant().predict(u)
    inv = KPModel(K=16, input_range=(0.1, 1.09), a=0.066, theta_init="eq28")
    lo, hi = eq29_bounds(16)
    e = inv.adapt(y, u, DT, 20.0, lo, hi)  # inverse: displacement in, temperature out
    first = np.sqrt(np.mean(e[: int(5 / DT)] ** 2))
    last = np.sqrt(np.mean(e[-int(5 / DT):] ** 2))
    assert last < 0.25 * first
    iu = np.triu_indices(16)
    assert np.all(inv.theta_[iu] >= lo[iu]) and np.all(inv.theta_[iu] <= hi[iu])
    # the fixed model after 30 s predicts the temperature to within 20 % relative RMS
    up = inv.predict(y)
    rel = np.sqrt(np.mean((u - up) ** 2)) / np.sqrt(np.mean(u ** 2))
    assert rel < 0.2
