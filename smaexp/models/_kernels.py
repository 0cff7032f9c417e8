"""Compiled inner loops of the KP and GLO-MAP models (numba, ``cache=True``, ``nogil``).

Private: the public classes in :mod:`smaexp.models.kp` and :mod:`smaexp.models.glomap`
validate their arguments and call these fast paths, which do not. Every array argument is a
C-contiguous float64 array (one compiled signature per kernel); scalars are float64.

KP memory layout: ``kappa`` is a full K x K array of which only the upper triangle
(i <= j) is used; the lower triangle stays exactly zero. ``state[0]`` holds the previous input
(``-inf`` after a reset, so that the first sample counts as rising). The ridge
``r(x) = clip(x / a, 0, 1)`` of eq. (14) is computed as ``clip(x * inv_a, 0, 1)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

from ._kp_columns import grow_columns, row_span

#: unsigned index steps: with unsigned indices numba adds no negative-index wrap-around to an
#: array access (and LLVM can vectorize the loops); int64 + uint64 would be a float in numba
_U1, _U2, _U3, _U4 = np.uint64(1), np.uint64(2), np.uint64(3), np.uint64(4)

_JIT = dict(cache=True, nogil=True)
#: a function called once per step (or more) that allocates nothing: compiled without numba's
#: reference counting (``_nrt=False``; why: ``smaexp/compiled/_loop_kernel.py``, ``_STEP``)
_STEP = dict(_JIT, _nrt=False)


# ----------------------------------------------------------------------------------------------
# KP operators, eqs (13)-(17)
# ----------------------------------------------------------------------------------------------

@njit(inline="always", **_STEP)
def _rise_row(kappa, theta, rv, i, K, J):
    """Row i, rising input: kappa_ij = max(kappa_ij, r(u - s_j)) for j >= i; returns the
    row's sum theta_ij kappa_ij and sum kappa_ij^2 (four interleaved accumulators). Columns
    from J on are zero and stay zero (rv_j = 0 there): skipped (:func:`row_span`)."""
    a0 = 0.0; a1 = 0.0; a2 = 0.0; a3 = 0.0
    q0 = 0.0; q1 = 0.0; q2 = 0.0; q3 = 0.0
    iu, full, reach, Ju = row_span(i, K, J)
    j = iu
    while j < reach:
        k0 = max(kappa[iu, j], rv[j]); k1 = max(kappa[iu, j + _U1], rv[j + _U1])
        k2 = max(kappa[iu, j + _U2], rv[j + _U2]); k3 = max(kappa[iu, j + _U3], rv[j + _U3])
        kappa[iu, j] = k0; kappa[iu, j + _U1] = k1; kappa[iu, j + _U2] = k2; kappa[iu, j + _U3] = k3
        a0 += theta[iu, j] * k0; a1 += theta[iu, j + _U1] * k1
        a2 += theta[iu, j + _U2] * k2; a3 += theta[iu, j + _U3] * k3
        q0 += k0 * k0; q1 += k1 * k1; q2 += k2 * k2; q3 += k3 * k3
        j += _U4
    j = full
    while j < Ju:
        k0 = max(kappa[iu, j], rv[j]); kappa[iu, j] = k0
        a0 += theta[iu, j] * k0; q0 += k0 * k0
        j += _U1
    return (a0 + a1) + (a2 + a3), (q0 + q1) + (q2 + q3)
@njit(inline="always", **_STEP)
def _fall_row(kappa, theta, r, i, K, J):
    """Row i, falling input: kappa_ij = min(kappa_ij, r(u - s_i)) for j >= i (r = 1 leaves
    the row unchanged); returns the row's two sums as :func:`_rise_row` (columns from J on
    zero: skipped, min(+0, r) = +0 for r >= 0)."""
    a0 = 0.0; a1 = 0.0; a2 = 0.0; a3 = 0.0
    q0 = 0.0; q1 = 0.0; q2 = 0.0; q3 = 0.0
    iu, full, reach, Ju = row_span(i, K, J)
    j = iu
    while j < reach:
        k0 = min(kappa[iu, j], r); k1 = min(kappa[iu, j + _U1], r)
        k2 = min(kappa[iu, j + _U2], r); k3 = min(kappa[iu, j + _U3], r)
        kappa[iu, j] = k0; kappa[iu, j + _U1] = k1; kappa[iu, j + _U2] = k2; kappa[iu, j + _U3] = k3
        a0 += theta[iu, j] * k0; a1 += theta[iu, j + _U1] * k1
        a2 += theta[iu, j + _U2] * k2; a3 += theta[iu, j + _U3] * k3
        q0 += k0 * k0; q1 += k1 * k1; q2 += k2 * k2; q3 += k3 * k3
        j += _U4
    j = full
    while j < Ju:
        k0 = min(kappa[iu, j], r); kappa[iu, j] = k0
        a0 += theta[iu, j] * k0; q0 += k0 * k0
        j += _U1
    return (a0 + a1) + (a2 + a3), (q0 + q1) + (q2 + q3)
@njit(inline="always", **_STEP)
def _kp_advance(kappa, theta, s, inv_a, state, u, rv):
    """Advance every operator by one (finite) input sample, eq. (16), and return the output
    ``sum theta_ij kappa_ij`` (eq. (17)) and ``kappa.kappa``.

    Rising input: kappa_ij = max(kappa_ij, r(u - s_j)); falling: kappa_ij = min(kappa_ij,
    r(u - s_i)); equal: unchanged. ``rv`` is scratch of length K. The sums use a fixed
    order (four interleaved accumulators per row, then rows in order), so every entry point
    (step, predict, adapt) gives bit-identical results.
    """
    y, kk, _ = kp_advance_cols(kappa, theta, s, inv_a, state, u, rv, s.shape[0])
    return y, kk


@njit(inline="always", **_STEP)
def kp_advance_cols(kappa, theta, s, inv_a, state, u, rv, J):
    """:func:`_kp_advance` where every column from ``J`` on is zero (:func:`zero_columns`;
    J = K: no such column): the same memory and sums, bit for bit, without the zero columns'
    work. Returns (output, kappa.kappa, J after the step: a rising input may reach further)."""
    K = s.shape[0]
    prev = state[0]
    y = 0.0
    kk = 0.0
    # A row whose diagonal kappa is 0 is all zero (kappa_ii is the row's maximum) and adds
    # exactly 0 to both sums; it stays zero unless a rising input lifts r(u - s_i) above 0.
    # Rows from J on have kappa_ii = 0 (their diagonal is in a zero column).
    if u > prev:
        for j in range(K):
            rv[j] = min(max((u - s[j]) * inv_a, 0.0), 1.0)
        J = grow_columns(rv, K, J)
        for i in range(J):
            if kappa[i, i] == 0.0 and rv[i] == 0.0:
                continue
            a, q = _rise_row(kappa, theta, rv, i, K, J)
            y += a
            kk += q
    elif u < prev:
        for i in range(J):
            if kappa[i, i] == 0.0:
                continue
            r = min(max((u - s[i]) * inv_a, 0.0), 1.0)
            a, q = _fall_row(kappa, theta, r, i, K, J)
            y += a
            kk += q
    else:
        for i in range(J):
            if kappa[i, i] == 0.0:
                continue
            a, q = _fall_row(kappa, theta, 1.0, i, K, J)
            y += a
            kk += q
    state[0] = u
    return y, kk, J


@njit(**_JIT)
def kp_step(kappa, theta, s, inv_a, state, u):
    """One sample: advance the memory with u and return the output; NaN (memory kept) if u is
    not finite."""
    if not np.isfinite(u):
        return np.nan
    rv = np.empty(s.shape[0])
    return _kp_advance(kappa, theta, s, inv_a, state, u, rv)[0]


@njit(**_JIT)
def kp_run(kappa, theta, s, inv_a, state, u, out):
    """Run the memory over a trajectory, writing each output into ``out``, eq. (17).

    Output is NaN (memory kept) where the input is not finite.
    """
    rv = np.empty(s.shape[0])
    for n in range(u.shape[0]):
        x = u[n]
        if np.isfinite(x):
            out[n] = _kp_advance(kappa, theta, s, inv_a, state, x, rv)[0]
        else:
            out[n] = np.nan


@njit(**_JIT)
def kp_regressors(kappa, s, inv_a, state, u, reg):
    """Fill ``reg[n, :]`` with the upper-triangle kappa vector (eq. (20) order: row-major
    over i <= j) after sample n. Rows of non-finite samples repeat the unchanged memory."""
    K = s.shape[0]
    rv = np.empty(K)
    zero = np.zeros((K, K))
    for n in range(u.shape[0]):
        x = u[n]
        if np.isfinite(x):
            _kp_advance(kappa, zero, s, inv_a, state, x, rv)
        c = 0
        for i in range(K):
            for j in range(i, K):
                reg[n, c] = kappa[i, j]
                c += 1


@njit(**_STEP)
def _kp_adapt_one(kappa, theta, s, inv_a, state, u, y, dt_gamma, lower, upper, rv):
    """One step of the normalized gradient law with projection, eqs. (25), (26), (29).

    Advances the memory with u, then e = y - theta.kappa, theta += dt gamma e kappa /
    (1 + kappa.kappa) and clips each weight to [lower, upper] (the caller keeps both within
    the finite doubles, so a weight can never become inf or NaN). Returns the a-priori error
    e; NaN (and no weight change) when u or y is not finite (a non-finite u also keeps the
    memory); no weight change either if the step itself is not finite.
    """
    return kp_adapt_cols(kappa, theta, s, inv_a, state, u, y, dt_gamma, lower, upper, rv,
                         s.shape[0])[0]


@njit(inline="always", **_STEP)
def kp_adapt_cols(kappa, theta, s, inv_a, state, u, y, dt_gamma, lower, upper, rv, J):
    """:func:`_kp_adapt_one` where every column from ``J`` on is zero (:func:`zero_columns`;
    J = K: none): the same memory, weights and error, bit for bit. Returns (e, J after it)."""
    if not np.isfinite(u):
        return np.nan, J
    yh, kk, J = kp_advance_cols(kappa, theta, s, inv_a, state, u, rv, J)
    if not np.isfinite(y):
        return np.nan, J
    e = y - yh
    g = dt_gamma * e / (1.0 + kk)
    if not np.isfinite(g):
        return e, J
    # kappa_ii is its row's maximum, so a row whose diagonal is 0 is all zero and is skipped
    # (the rows from J on among them). Inside a row the update runs over every j below J
    # without a test (so that LLVM vectorizes it): a zero kappa_ij adds g * 0 = 0 to a weight
    # already inside its bounds (projected before the first step), which leaves its value as
    # it is. (unsigned indices: numba then adds no negative-index wrap-around to each access)
    Ju = uint64(J)
    for i in range(Ju):
        if kappa[i, i] == 0.0:
            continue
        _update_row(kappa, theta, lower, upper, g, i, Ju)
    return e, J


@njit(inline="always", **_STEP)
def _update_row(kappa, theta, lower, upper, g, i, Ku):
    """Row i of the weight update eq. (26) with projection onto [lower, upper] (also the
    compiled loop's fused update and probe, smaexp.compiled._loop_kp)."""
    for j in range(i, Ku):
        k = kappa[i, j]
        t = theta[i, j] + g * k
        lo = lower[i, j]
        hi = upper[i, j]
        t = lo if t < lo else t
        t = hi if t > hi else t
        theta[i, j] = t


@njit(**_STEP)
def _project(theta, lower, upper):
    """Clip every upper-triangle weight to [lower, upper] (the projection of eq. (26))."""
    K = theta.shape[0]
    for i in range(K):
        for j in range(i, K):
            t = theta[i, j]
            lo = lower[i, j]
            hi = upper[i, j]
            t = lo if t < lo else t
            t = hi if t > hi else t
            theta[i, j] = t


@njit(**_JIT)
def kp_adapt_step(kappa, theta, s, inv_a, state, u, y, dt_gamma, lower, upper):
    """Single-sample entry point of :func:`_kp_adapt_one`; projects the weights first."""
    _project(theta, lower, upper)
    rv = np.empty(s.shape[0])
    return _kp_adapt_one(kappa, theta, s, inv_a, state, u, y, dt_gamma, lower, upper, rv)


@njit(**_JIT)
def kp_adapt(kappa, theta, s, inv_a, state, u, y, dt_gamma, lower, upper, errors,
             record_every, history):
    """The adaptive law over a trajectory; a-priori errors into ``errors``; if
    ``record_every > 0`` the weights after every ``record_every``-th sample into ``history``.
    The weights are projected onto their bounds first, as :func:`kp_adapt_step` does, so that
    :func:`_kp_adapt_one` may leave the weights of zero kappa untouched."""
    _project(theta, lower, upper)
    rv = np.empty(s.shape[0])
    h = 0
    for n in range(u.shape[0]):
        errors[n] = _kp_adapt_one(kappa, theta, s, inv_a, state, u[n], y[n], dt_gamma,
                                  lower, upper, rv)
        if record_every > 0 and (n + 1) % record_every == 0:
            history[h] = theta
            h += 1


# ----------------------------------------------------------------------------------------------
# GLO-MAP, eqs (35)-(40)
# ----------------------------------------------------------------------------------------------

@njit(**_STEP)
def _glo_weight(x):
    """Weight function w(x) = 1 - x^2 (3 - 2|x|) on [-1, 1], zero outside (Table 2)."""
    ax = abs(x)
    if ax >= 1.0:
        return 0.0
    return 1.0 - x * x * (3.0 - 2.0 * ax)


@njit(**_STEP)
def _glo_locate(X, lo, inv_h, n_el):
    """Element index l and local coordinate x in [0, 1] of the (clipped) global input X."""
    g = (X - lo) * inv_h
    if g < 0.0:
        g = 0.0
    if g > n_el:
        g = float(n_el)
    l = int(np.floor(g))
    if l > n_el - 1:
        l = n_el - 1
    return l, g - l


@njit(**_STEP)
def _glo_local(x, P, thesis, vals):
    """Fill vals[0:m] (left node) and vals[m:2m] (right node) with the products of weight and
    basis, eq. (37); m = degree + 1. General form: right node uses local coordinate x - 1."""
    m = P.shape[0]
    wl = _glo_weight(x)
    wr = _glo_weight(x - 1.0)
    xr = x if thesis else x - 1.0
    for k in range(m):
        pl = 0.0
        pr = 0.0
        for q in range(m - 1, -1, -1):
            pl = pl * x + P[k, q]
            pr = pr * xr + P[k, q]
        vals[k] = wl * pl
        vals[m + k] = wr * pr


@njit(**_JIT)
def glo_features(X, lo, inv_h, n_el, P, thesis, out):
    """Feature matrix W (eq. (37)) per sample into ``out`` (zeroed by the caller); rows of
    non-finite samples are NaN."""
    m = P.shape[0]
    vals = np.empty(2 * m)
    for n in range(X.shape[0]):
        x = X[n]
        if not np.isfinite(x):
            for c in range(out.shape[1]):
                out[n, c] = np.nan
            continue
        l, xl = _glo_locate(x, lo, inv_h, n_el)
        _glo_local(xl, P, thesis, vals)
        for c in range(2 * m):
            out[n, l * m + c] = vals[c]


@njit(**_JIT)
def glo_predict(X, lo, inv_h, n_el, P, thesis, C, out):
    """Network output C.W (eq. (37)) per sample; NaN where the input is not finite."""
    m = P.shape[0]
    vals = np.empty(2 * m)
    for n in range(X.shape[0]):
        x = X[n]
        if not np.isfinite(x):
            out[n] = np.nan
            continue
        l, xl = _glo_locate(x, lo, inv_h, n_el)
        _glo_local(xl, P, thesis, vals)
        y = 0.0
        b = l * m
        for c in range(2 * m):
            y += C[b + c] * vals[c]
        out[n] = y


@njit(**_STEP)
def _glo_adapt_one(x, y, lo, inv_h, n_el, P, thesis, C, dt, gain, G, vals, upd):
    """One step of the gradient law, eqs. (38)-(40): eps = (y - C.W) / (1 + W.W),
    C += dt Gamma eps W. ``G`` is the gain matrix, or empty (0 x 0) to use scalar ``gain``.
    Returns the a-priori error y - C.W; NaN (no update) when x or y is not finite."""
    if not (np.isfinite(x) and np.isfinite(y)):
        return np.nan
    m = P.shape[0]
    l, xl = _glo_locate(x, lo, inv_h, n_el)
    _glo_local(xl, P, thesis, vals)
    b = l * m
    yh = 0.0
    ww = 0.0
    for c in range(2 * m):
        v = vals[c]
        yh += C[b + c] * v
        ww += v * v
    e = y - yh
    eps = e / (1.0 + ww)
    if not np.isfinite(eps):
        return e
    nc = C.shape[0]
    if G.shape[0] == 0:
        g = dt * gain * eps
        for c in range(2 * m):
            t = C[b + c] + g * vals[c]
            if np.isfinite(t):
                C[b + c] = t
    else:
        g = dt * eps
        for r in range(nc):
            acc = 0.0
            for c in range(2 * m):
                acc += G[r, b + c] * vals[c]
            upd[r] = C[r] + g * acc
        ok = True
        for r in range(nc):
            if not np.isfinite(upd[r]):
                ok = False
        if ok:
            for r in range(nc):
                C[r] = upd[r]
    return e


@njit(**_JIT)
def glo_adapt_step(x, y, lo, inv_h, n_el, P, thesis, C, dt, gain, G):
    """Single-sample entry point of :func:`_glo_adapt_one`."""
    m = P.shape[0]
    vals = np.empty(2 * m)
    upd = np.empty(C.shape[0])
    return _glo_adapt_one(x, y, lo, inv_h, n_el, P, thesis, C, dt, gain, G, vals, upd)


@njit(**_JIT)
def glo_adapt(X, Y, lo, inv_h, n_el, P, thesis, C, dt, gain, G, errors, record_every, history):
    """The gradient law over a trajectory; a-priori errors into ``errors``; coefficients after
    every ``record_every``-th sample into ``history`` when ``record_every > 0``."""
    m = P.shape[0]
    vals = np.empty(2 * m)
    upd = np.empty(C.shape[0])
    h = 0
    for n in range(X.shape[0]):
        errors[n] = _glo_adapt_one(X[n], Y[n], lo, inv_h, n_el, P, thesis, C, dt, gain, G,
                                   vals, upd)
        if record_every > 0 and (n + 1) % record_every == 0:
            history[h] = C
            h += 1
