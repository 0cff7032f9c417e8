"""The KP model's steps inside the compiled loop (numba): the inverse KP controllers' identification
and command (:class:`~smaexp.control.inverse.InverseKPController._model_step`), the command
memory's probe and the weight records (``InverseBase._record``).

Private to :mod:`smaexp.compiled._loop_block` and :mod:`smaexp.compiled._loop_kppi`; the array layouts
are in :mod:`smaexp.compiled._loop_kernel`. Every function repeats the Python code's floating-point
operations in its order, around the models' own kernels (:mod:`smaexp.models._kernels`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

from ..models._kernels import (_U1, _U2, _U3, _U4, _fall_row, _kp_adapt_one, _kp_advance,
                               _rise_row, _update_row, kp_adapt_cols, kp_advance_cols)
from ..models._kp_columns import grow_columns, row_span, zero_columns
from ._loop_kernel import (A_ADAPT, A_COOL, A_DTG, A_EVERY, A_GHI, A_GLO, A_RATE, A_TRACK,
                           A_WIRE, B_NEXTW, C_GLO, kp_output, log_add)

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: a function called once per step (or more) that allocates nothing: compiled without numba's
#: reference counting (``_nrt=False``; why: ``smaexp/compiled/_loop_kernel.py``, ``_STEP``)
_STEP = dict(_JIT, _nrt=False)


@njit(**_STEP)
def _kp_step(kappa, theta, s, inv_a, state, u, rv):
    """kp_step (KPMemory.step) with a scratch row given."""
    if not np.isfinite(u):
        return np.nan
    return _kp_advance(kappa, theta, s, inv_a, state, u, rv)[0]


@njit(inline="always", **_STEP)
def _probe_rise(src, theta, rv, i, K, J):
    """Row i's sum theta_ij kappa_ij after a rising sample, as _rise_row computes it (same
    four interleaved accumulators, the zero columns from J on skipped), writing nothing."""
    a0 = 0.0; a1 = 0.0; a2 = 0.0; a3 = 0.0
    iu, full, reach, Ju = row_span(i, K, J)
    j = iu
    while j < reach:
        a0 += theta[iu, j] * max(src[iu, j], rv[j]); a1 += theta[iu, j + _U1] * max(src[iu, j + _U1], rv[j + _U1])
        a2 += theta[iu, j + _U2] * max(src[iu, j + _U2], rv[j + _U2]); a3 += theta[iu, j + _U3] * max(src[iu, j + _U3], rv[j + _U3])
        j += _U4
    j = full
    while j < Ju:
        a0 += theta[iu, j] * max(src[iu, j], rv[j])
        j += _U1
    return (a0 + a1) + (a2 + a3)


@njit(inline="always", **_STEP)
def _probe_fall(src, theta, r, i, K, J):
    """Row i's sum after a falling (or equal, r = 1) sample, as _fall_row, writing nothing."""
    a0 = 0.0; a1 = 0.0; a2 = 0.0; a3 = 0.0
    iu, full, reach, Ju = row_span(i, K, J)
    j = iu
    while j < reach:
        a0 += theta[iu, j] * min(src[iu, j], r); a1 += theta[iu, j + _U1] * min(src[iu, j + _U1], r)
        a2 += theta[iu, j + _U2] * min(src[iu, j + _U2], r); a3 += theta[iu, j + _U3] * min(src[iu, j + _U3], r)
        j += _U4
    j = full
    while j < Ju:
        a0 += theta[iu, j] * min(src[iu, j], r)
        j += _U1
    return (a0 + a1) + (a2 + a3)


@njit(**_STEP)
def _kp_probe(src, theta, s, inv_a, prev, u, rv):
    """The output of ``KPMemory.step(u)`` on a copy of the memory ``src`` whose last input is
    ``prev`` (``copy_from`` then ``step``: the inverse controller's command from the wire's
    history), without making the copy: _kp_advance's operations and sums, in its order."""
    if not np.isfinite(u):
        return np.nan
    K = s.shape[0]
    y = 0.0
    if u > prev:
        for j in range(K):
            rv[j] = min(max((u - s[j]) * inv_a, 0.0), 1.0)
        for i in range(K):
            if src[i, i] == 0.0 and rv[i] == 0.0:
                continue
            y += _probe_rise(src, theta, rv, i, K, K)
    elif u < prev:
        for i in range(K):
            if src[i, i] == 0.0:
                continue
            r = min(max((u - s[i]) * inv_a, 0.0), 1.0)
            y += _probe_fall(src, theta, r, i, K, K)
    else:
        for i in range(K):
            if src[i, i] == 0.0:
                continue
            y += _probe_fall(src, theta, 1.0, i, K, K)
    return y


# ---------------------------------------------------------------------------------------------
# Row sums kept while the weights are fixed (KP + PI, the inverse KP with ``adapt: false``)
#
# With theta fixed, a row whose kappa does not change sums to the same bits again, so its sum
# is taken from ``kc`` instead: the output is the same sum of the same row sums in the same
# order, and each changed row is summed by the same code. Which rows change is read off two
# invariants of the KP memory (eq. (16)) with its grid ascending, the ridge r(x) =
# clip(x * inv_a, 0, 1) monotone (as it is in floating point: a rounded difference, a product
# with inv_a > 0 and a clip are each monotone) and ``prev`` its last finite input (-inf after a
# reset), for i <= j:
#   (1) kappa_ij >= r(prev - s_j)   (2) kappa_ij <= kappa_ii.
# Both hold at a reset (kappa = 0, prev = -inf) and are kept by every step: rising to u,
# max(kappa_ij, r(u - s_j)) >= r(u - s_j) and <= max(kappa_ii, r(u - s_i)) as r(u - s_j) <=
# r(u - s_i); falling, min(kappa_ij, r(u - s_i)) >= min(r(prev - s_j), r(u - s_i)) >= r(u - s_j)
# and <= min(kappa_ii, r(u - s_i)). So a falling input changes row i only if r(u - s_i) <
# kappa_ii (2), an equal one changes nothing, and a rising one only at the columns where
# r(u - s_j) > r(prev - s_j) (1), and only where r(u - s_j) > kappa_ij. The block's first use
# checks both invariants over the whole memory (its state comes from outside the block) and
# keeps no sums if one fails. ``kc``: [0, K) scratch, [K, 2K) the row sums, kc[2K] the state
# (0: to check, 1: valid, -1: not used in this block), kc[2K + 1] the adaptive step's zero
# columns (:func:`_zero_columns`).
# ---------------------------------------------------------------------------------------------

@njit(inline="always", **_STEP)
def _ridge(x, inv_a):
    return min(max(x * inv_a, 0.0), 1.0)


@njit(inline="always", **_STEP)
def _row_sum(kappa, theta, i, K):
    """Row i's sum theta_ij kappa_ij as _rise_row / _fall_row compute it for an unchanged row."""
    a0 = 0.0; a1 = 0.0; a2 = 0.0; a3 = 0.0
    iu = uint64(i)
    Ku = uint64(K)
    j = iu
    while j + _U3 < Ku:
        a0 += theta[iu, j] * kappa[iu, j]; a1 += theta[iu, j + _U1] * kappa[iu, j + _U1]
        a2 += theta[iu, j + _U2] * kappa[iu, j + _U2]; a3 += theta[iu, j + _U3] * kappa[iu, j + _U3]
        j += _U4
    while j < Ku:
        a0 += theta[iu, j] * kappa[iu, j]
        j += _U1
    return (a0 + a1) + (a2 + a3)


@njit(**_STEP)
def _sums_ready(kappa, theta, s, inv_a, prev, kc):
    """True if the row sums in ``kc`` may be used: checked (and summed) on the block's first
    use."""
    K = s.shape[0]
    flag = kc[2 * K]
    if flag != 0.0:
        return flag > 0.0
    ok = inv_a > 0.0 and inv_a < np.inf and not prev != prev
    for j in range(1, K):
        if not s[j - 1] <= s[j]:
            ok = False
    for i in range(K):
        if not ok:
            break
        kii = kappa[i, i]
        if not (kii <= 1.0):
            ok = False
        for j in range(i, K):
            k = kappa[i, j]
            if not (k >= 0.0 and k <= kii and k >= _ridge(prev - s[j], inv_a)):
                ok = False
    if ok:
        for i in range(K):
            kc[K + i] = _row_sum(kappa, theta, i, K)
    kc[2 * K] = 1.0 if ok else -1.0
    return ok


@njit(inline="always", **_STEP)
def _band(s, inv_a, prev, u, rv, K):
    """rv = r(u - s_j) (u > prev) and columns [jlo, jhi] holding every column where it exceeds
    r(prev - s_j): before jlo r(prev - s_j) = 1, after jhi r(u - s_j) = 0."""
    jlo = 0
    while jlo < K and (prev - s[jlo]) * inv_a >= 1.0:
        jlo += 1
    jhi = -1
    for j in range(K):
        rn = min(max((u - s[j]) * inv_a, 0.0), 1.0)
        rv[j] = rn
        if rn > 0.0:
            jhi = j
    return jlo, jhi


@njit(inline="always", **_STEP)
def _rises(kappa, rv, i, jlo, jhi):
    """Whether a rising input changes row i (the band's columns only, by invariant (1))."""
    for j in range(max(i, jlo), jhi + 1):
        if rv[j] > kappa[i, j]:
            return True
    return False


@njit(**_STEP)
def _kp_step_sums(kappa, theta, s, inv_a, state, u, rv, kc):
    """_kp_step with fixed weights: the same output, from the kept row sums."""
    if not np.isfinite(u):
        return np.nan
    prev = state[0]
    if kc.shape[0] == 0 or not _sums_ready(kappa, theta, s, inv_a, prev, kc):
        return _kp_advance(kappa, theta, s, inv_a, state, u, rv)[0]
    K = s.shape[0]
    y = 0.0
    if u > prev:
        jlo, jhi = _band(s, inv_a, prev, u, rv, K)
        for i in range(K):
            if kappa[i, i] == 0.0 and rv[i] == 0.0:
                continue
            if i <= jhi and _rises(kappa, rv, i, jlo, jhi):
                kc[K + i] = _rise_row(kappa, theta, rv, i, K, K)[0]
            y += kc[K + i]
    elif u < prev:
        for i in range(K):
            kii = kappa[i, i]
            if kii == 0.0:
                continue
            r = min(max((u - s[i]) * inv_a, 0.0), 1.0)
            if r < kii:
                kc[K + i] = _fall_row(kappa, theta, r, i, K, K)[0]
            y += kc[K + i]
    else:
        for i in range(K):
            if kappa[i, i] != 0.0:
                y += kc[K + i]
    state[0] = u
    return y


@njit(**_STEP)
def _kp_probe_sums(src, theta, s, inv_a, prev, u, rv, kc):
    """_kp_probe with fixed weights: the same output, from the row sums kept for ``src`` (whose
    last input is ``prev``)."""
    if not np.isfinite(u):
        return np.nan
    if kc.shape[0] == 0 or not _sums_ready(src, theta, s, inv_a, prev, kc):
        return _kp_probe(src, theta, s, inv_a, prev, u, rv)
    K = s.shape[0]
    y = 0.0
    if u > prev:
        jlo, jhi = _band(s, inv_a, prev, u, rv, K)
        for i in range(K):
            if src[i, i] == 0.0 and rv[i] == 0.0:
                continue
            if i <= jhi and _rises(src, rv, i, jlo, jhi):
                y += _probe_rise(src, theta, rv, i, K, K)
            else:
                y += kc[K + i]
    elif u < prev:
        for i in range(K):
            kii = src[i, i]
            if kii == 0.0:
                continue
            r = min(max((u - s[i]) * inv_a, 0.0), 1.0)
            y += _probe_fall(src, theta, r, i, K, K) if r < kii else kc[K + i]
    else:
        for i in range(K):
            if src[i, i] != 0.0:
                y += kc[K + i]
    return y


@njit(**_STEP)
def _record(cs, cp, t, pred, theta, c0, c1, c2, kind, wt, wrows, wn):
    """InverseBase._record: the weight vector at ``t`` (KP, KP + PI: the upper triangle row by row;
    GLO-MAP: g11, then the rate and cooling networks' coefficients), then the prediction (for a
    viewer's ``write_model``)."""
    n = wn[0]
    wt[n] = t
    c = 0
    if kind != C_GLO:  # KP, KP + PI
        K = theta.shape[0]
        for i in range(K):
            for j in range(i, K):
                wrows[n, c] = theta[i, j]
                c += 1
    else:
        for x in c0:
            wrows[n, c] = x
            c += 1
        if cp[A_RATE] != 0.0:
            for x in c1:
                wrows[n, c] = x
                c += 1
        if cp[A_COOL] != 0.0:
            for x in c2:
                wrows[n, c] = x
                c += 1
    wrows[n, c] = pred
    wn[0] = n + 1
    every = cp[A_EVERY]
    cs[B_NEXTW] += every
    while cs[B_NEXTW] <= t:
        cs[B_NEXTW] += every


@njit(inline="always", **_STEP)
def _kp_model(cp, t, reference, d, T, dt, theta, blo, bhi, grid, inv_a, kid, sid, kcmd, scmd,
              rv, flat, kc, lg, lgs):
    """InverseKPController._model_step: (T_cmd unclipped, prediction, error). The caller
    projects the weights before the first adaptation of a call (``kp_adapt_step`` projects
    before every one: after the first, the law keeps every weight inside its bounds, so the
    later projections leave every bit as it is). Without adaptation the identification memory
    and the command's probe use the row sums kept in ``kc``."""
    if (cp[A_ADAPT] != 0.0 and cp[A_GLO] <= d <= cp[A_GHI] and cp[A_TRACK] != 0.0
            and cp[A_WIRE] != 0.0):
        e, cmd = _adapt_probe(kid, theta, grid, inv_a, sid, d, T, cp[A_DTG], blo, bhi, rv,
                              reference, kc)
        pred = T - e if e == e else kp_output(theta, kid, flat)
        log_add(lg, lgs, t, e, cp[A_GLO] <= d <= cp[A_GHI])
        return cmd, pred, e
    if cp[A_ADAPT] != 0.0 and cp[A_GLO] <= d <= cp[A_GHI]:
        e = _adapt_one(kid, theta, grid, inv_a, sid, d, T, cp[A_DTG], blo, bhi, rv, kc)
        pred = T - e if e == e else kp_output(theta, kid, flat)
    elif cp[A_ADAPT] == 0.0:
        kc[2 * grid.shape[0] + 1] = 0.0  # the memory steps here: its zero columns to be found again
        pred = _kp_step_sums(kid, theta, grid, inv_a, sid, d, rv, kc)
        e = T - pred
    else:
        kc[2 * grid.shape[0] + 1] = 0.0
        pred = _kp_step(kid, theta, grid, inv_a, sid, d, rv)
        e = T - pred
    log_add(lg, lgs, t, e, cp[A_GLO] <= d <= cp[A_GHI])
    if cp[A_TRACK] == 0.0:
        return reference, pred, e
    if cp[A_WIRE] != 0.0:  # the command memory is made from the last reference at the sync
        if cp[A_ADAPT] == 0.0:
            return _kp_probe_sums(kid, theta, grid, inv_a, sid[0], reference, rv, kc), pred, e
        return _kp_probe(kid, theta, grid, inv_a, sid[0], reference, rv), pred, e
    return _kp_step(kcmd, theta, grid, inv_a, scmd, reference, rv), pred, e


#: a call: inlined, the block call was no faster (291-401 against 290-302 ns a step, 3 pairs;
#: in a small loop of its own 111 against 136, and with reference counting on 176 against 136)
@njit(**_STEP)
def _adapt_probe(kid, theta, grid, inv_a, sid, d, T, dtg, blo, bhi, rv, reference, kc):
    """``_kp_adapt_one`` then ``_kp_probe(kid, theta, ..., sid[0], reference)`` (the adaptive
    KP with ``command_history: wire``) in one pass over the rows after the advance: row i's
    weights are updated (eq. (26) with projection), then the probe's row sum reads them. The
    probe's row i reads only row i of theta, which is final once its update is done, so every
    weight and every sum is the one the two calls give, operation by operation and in their
    order. The memory's zero columns (``kc[2K + 1]``, :func:`_zero_columns`) are skipped
    by the advance, the update and the probe: the same bits. Returns (e, command); the cases
    in which ``_kp_adapt_one`` changes no weight (a non-finite d, T or step) go through the
    two calls themselves."""
    if not np.isfinite(d):
        e = _kp_adapt_one(kid, theta, grid, inv_a, sid, d, T, dtg, blo, bhi, rv)
        return e, _kp_probe(kid, theta, grid, inv_a, sid[0], reference, rv)
    J = _zero_columns(kc, kid, theta, blo, bhi, inv_a)
    yh, kk, J = kp_advance_cols(kid, theta, grid, inv_a, sid, d, rv, J)
    K = grid.shape[0]
    kc[2 * K + 1] = J + 1.0
    if not np.isfinite(T):
        return np.nan, _kp_probe(kid, theta, grid, inv_a, sid[0], reference, rv)
    e = T - yh
    g = dtg * e / (1.0 + kk)
    if not np.isfinite(g) or not np.isfinite(reference):
        if np.isfinite(g):
            _kp_update(kid, theta, blo, bhi, g)
        return e, _kp_probe(kid, theta, grid, inv_a, sid[0], reference, rv)
    Ju = uint64(J)
    prev = sid[0]
    y = 0.0
    if reference > prev:
        for j in range(K):
            rv[j] = min(max((reference - grid[j]) * inv_a, 0.0), 1.0)
        Jp = grow_columns(rv, K, J)  # the probe's memory reaches as far as the reference
        for i in range(Jp):
            if kid[i, i] == 0.0:
                if rv[i] == 0.0:
                    continue
            else:
                _update_row(kid, theta, blo, bhi, g, i, Ju)
            y += _probe_rise(kid, theta, rv, i, K, Jp)
    elif reference < prev:
        for i in range(J):
            if kid[i, i] == 0.0:
                continue
            _update_row(kid, theta, blo, bhi, g, i, Ju)
            r = min(max((reference - grid[i]) * inv_a, 0.0), 1.0)
            y += _probe_fall(kid, theta, r, i, K, J)
    else:
        for i in range(J):
            if kid[i, i] == 0.0:
                continue
            _update_row(kid, theta, blo, bhi, g, i, Ju)
            y += _probe_fall(kid, theta, 1.0, i, K, J)
    return e, y


@njit(**_STEP)
def _adapt_one(kid, theta, grid, inv_a, sid, d, T, dtg, blo, bhi, rv, kc):
    """``_kp_adapt_one`` (eqs. (25), (26), (29)) with the memory's zero columns skipped by the
    advance and the update (:func:`_zero_columns`): the same memory, weights and error."""
    J = _zero_columns(kc, kid, theta, blo, bhi, inv_a)
    e, J = kp_adapt_cols(kid, theta, grid, inv_a, sid, d, T, dtg, blo, bhi, rv, J)
    kc[2 * grid.shape[0] + 1] = J + 1.0
    return e


@njit(inline="always", **_STEP)
def _zero_columns(kc, kid, theta, blo, bhi, inv_a):
    """The identification memory's first zero column J (:func:`smaexp.models._kp_columns.zero_columns`),
    kept in ``kc[2K + 1]`` as J + 1 while the adaptive step keeps it (0: to find, as at a
    block's start and after any other step of the memory)."""
    K = kid.shape[0]
    c = kc[2 * K + 1]
    if c > 0.0:
        return int(c) - 1
    return zero_columns(kid, theta, blo, bhi, inv_a)


@njit(inline="always", **_STEP)
def kc_reset(kc):
    """A block's start: the row sums to check, the zero columns to find (the memory and the
    weights may have been set from outside since the last block)."""
    n = kc.shape[0]  # 2K + 2 (KP), 1 (another controller's placeholder)
    if n > 0:
        kc[n - 1] = 0.0
    if n > 1:
        kc[n - 2] = 0.0


@njit(inline="always", **_STEP)
def _kp_update(kappa, theta, lower, upper, g):
    """_kp_adapt_one's weight update (rows whose diagonal kappa is 0 skipped, as there)."""
    Ku = uint64(kappa.shape[0])
    for i in range(Ku):
        if kappa[i, i] == 0.0:
            continue
        _update_row(kappa, theta, lower, upper, g, i, Ku)

