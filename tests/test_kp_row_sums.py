"""The compiled loop's kept row sums (smaexp.compiled._loop_kp, fixed weights) against the full
passes they replace: every output and every kappa bit for bit, on random input histories with
reversals, repeats, non-finite samples, resets and memories set from outside the block."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("numba")

from smaexp.compiled._loop_kp import (_kp_probe, _kp_probe_sums, _kp_step,  # noqa: E402
                                      _kp_step_sums)


def _memory(K, lo=0.0, hi=10.0):
    grid = np.linspace(lo, hi, K)
    inv_a = float((K - 1) / (hi - lo))
    return grid, inv_a, np.zeros((K, K)), np.array([-np.inf])


def _inputs(draw_seed, n, K):
    """A noisy wandering input (small reversals), jumps, exact repeats and a NaN now and then."""
    rng = np.random.default_rng(draw_seed)
    u = np.cumsum(rng.normal(0.0, 0.3, n)) + 5.0
    u[rng.random(n) < 0.05] = rng.uniform(-1.0, 11.0)
    rep = rng.random(n) < 0.1
    u[1:][rep[1:]] = u[:-1][rep[1:]]
    u[rng.random(n) < 0.02] = np.nan
    return u


def _run(K, seed, n, refs_seed):
    grid, inv_a, kappa, state = _memory(K)
    rng = np.random.default_rng(seed)
    theta = rng.standard_normal((K, K)) * 10.0 ** rng.uniform(-2, 2, (K, K))
    theta = np.triu(theta)
    u = _inputs(seed, n, K)
    r = _inputs(refs_seed, n, K)
    k_full, s_full = kappa.copy(), state.copy()
    k_sum, s_sum = kappa.copy(), state.copy()
    rv1, rv2 = np.empty(K), np.empty(K)
    kc = np.zeros(2 * K + 1)
    for i in range(n):
        if i % 97 == 0:
            kc[-1] = 0.0  # a new block: checked again
        y_full = _kp_step(k_full, theta, grid, inv_a, s_full, u[i], rv1)
        y_sum = _kp_step_sums(k_sum, theta, grid, inv_a, s_sum, u[i], rv2, kc)
        assert np.array_equal(k_full, k_sum)
        assert s_full[0] == s_sum[0] or (np.isnan(s_full[0]) and np.isnan(s_sum[0]))
        assert (y_full == y_sum) or (np.isnan(y_full) and np.isnan(y_sum)), (i, y_full, y_sum)
        p_full = _kp_probe(k_full, theta, grid, inv_a, s_full[0], r[i], rv1)
        p_sum = _kp_probe_sums(k_sum, theta, grid, inv_a, s_sum[0], r[i], rv2, kc)
        assert (p_full == p_sum) or (np.isnan(p_full) and np.isnan(p_sum)), (i, p_full, p_sum)
        assert np.array_equal(k_full, k_sum)  # the probe writes nothing
    return kc


@settings(max_examples=25, deadline=None)
@given(K=st.integers(2, 24), seed=st.integers(0, 2**31), refs=st.integers(0, 2**31))
def test_row_sums_give_every_bit_of_the_full_passes(K, seed, refs):
    kc = _run(K, seed, 400, refs)
    assert kc[-1] == 1.0  # the sums were used, not the fallback


def test_a_memory_set_from_outside_that_breaks_the_invariants_is_summed_in_full():
    """A kappa no KP history can make (a row above its diagonal): the block keeps no sums
    (state -1) and the outputs are still the full passes'."""
    K = 6
    grid, inv_a, kappa, state = _memory(K)
    theta = np.triu(np.ones((K, K)))
    kappa[0, 0], kappa[0, 3] = 0.2, 0.9  # kappa_03 > kappa_00: invariant (2) broken
    state[0] = 5.0
    k2, s2 = kappa.copy(), state.copy()
    kc = np.zeros(2 * K + 1)
    rv = np.empty(K)
    for u in (6.0, 4.0, 4.0, 7.5, 2.0):
        a = _kp_step(kappa, theta, grid, inv_a, state, u, rv)
        b = _kp_step_sums(k2, theta, grid, inv_a, s2, u, rv, kc)
        assert a == b and np.array_equal(kappa, k2)
    assert kc[-1] == -1.0


def test_the_sums_are_checked_again_each_block():
    """The sums belong to the memory they were made from: a memory replaced between blocks (a
    sync, a restore) is summed again once the block's state is reset to 0, as run_steps does;
    kept without the reset they would be the old memory's (what the reset is for)."""
    K = 8
    grid, inv_a, _, _ = _memory(K)
    theta = np.triu(np.arange(1.0, K * K + 1.0).reshape(K, K))
    rv = np.empty(K)

    def memory_at(u):
        kappa, state = np.zeros((K, K)), np.array([-np.inf])
        _kp_step(kappa, theta, grid, inv_a, state, u, rv)
        return kappa, state

    k4, s4 = memory_at(4.0)
    truth = _kp_step(k4, theta, grid, inv_a, s4, 4.0, rv)
    for reset, expect_same in ((True, True), (False, False)):
        kc = np.zeros(2 * K + 1)
        kappa, state = memory_at(7.0)
        _kp_step_sums(kappa, theta, grid, inv_a, state, 7.0, rv, kc)
        assert kc[-1] == 1.0
        kappa[:], state[:] = memory_at(4.0)  # replaced from outside the block
        if reset:
            kc[-1] = 0.0
        got = _kp_step_sums(kappa, theta, grid, inv_a, state, 4.0, rv, kc)  # an equal input
        assert (got == truth) is expect_same
