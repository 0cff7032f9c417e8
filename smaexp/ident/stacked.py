"""One model fitted to several runs: stacked least squares and the adaptive law run by run.

Each run's operator memory starts fresh (a recording starts from its own history, not from the
end of the previous run), so a KP model's regressors (eq. (18): ``y = R theta`` for a given
input history) are computed per run from the reset state and stacked; the offline fit solves

    min  sum_runs |R_r theta - y_r|^2 + ridge |theta|^2     subject to  lower <= theta <= upper

(the ridge spares theta_00: with the default grid it is the output's offset, see
:func:`smaexp.ident.fitting.kp_range`, and shrinking it would bias every prediction)

without holding the stacked matrix: each run's rows are folded into an upper-triangular factor
(``R_acc, b_acc = qr([R_acc; R_r]), Q^T [b_acc; y_r]``), whose small ``N x N`` problem has the
same minimiser (``|R theta - y|^2 = |R_acc theta - b_acc|^2 + const``). Samples with a
non-finite input or output are left out (the memory still runs through them).

GLO-MAP has no memory (eq. (37)): its runs are simply concatenated.

Online (``adapt_runs``): the adaptive law (KP eqs. (25), (26), (29); GLO-MAP eqs. (38)-(40))
runs over the runs in order, the weights carried on, the memory reset at each run's start.

Bounds ``monotone`` (ours, for drive -> displacement models): every weight except theta_00 (the
always-on operator (0, 0), i.e. the output's offset, see :func:`smaexp.ident.fitting.kp_range`)
has the sign of the input-output correlation: a KP output with one-signed weights moves one way
as the input rises and the other as it falls, as a wire's position does with its heating. It
keeps the weights of operators the data hardly switches from growing without bound (a
step-only training set leaves most of them unexcited).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SpecError
from ..models.kp import kp_bounds

__all__ = ["kp_bound_matrices", "kp_fit_runs", "glomap_fit_runs", "adapt_runs", "correlation_sign"]


def correlation_sign(us, ys) -> float:
    """+1 or -1: the sign of the correlation of the inputs and outputs (finite pairs)."""
    u = np.concatenate([np.asarray(a, dtype=float) for a in us])
    y = np.concatenate([np.asarray(a, dtype=float) for a in ys])
    ok = np.isfinite(u) & np.isfinite(y)
    if ok.sum() < 2:
        return 1.0
    c = float(np.mean((u[ok] - u[ok].mean()) * (y[ok] - y[ok].mean())))
    return -1.0 if c < 0 else 1.0


def kp_bound_matrices(K: int, rule: str, sign: float = 1.0):
    """``(lower, upper)`` K x K arrays for a bounds rule, or ``(None, None)`` for ``none``."""
    if rule == "none":
        return None, None
    if rule == "monotone":
        lower = np.zeros((K, K))
        upper = np.zeros((K, K))
        iu = np.triu_indices(K)
        if sign >= 0:
            upper[iu] = np.inf
        else:
            lower[iu] = -np.inf
        lower[0, 0], upper[0, 0] = -np.inf, np.inf
        return lower, upper
    return kp_bounds(K, rule)


def _fold(acc, R, y):
    """Fold rows ``[R | y]`` into the triangular factor ``acc`` of ``[R_all | y_all]``
    (``numpy.linalg.qr`` in mode ``r``: no Q is formed)."""
    M = np.column_stack([R, y])
    if acc is not None:
        M = np.vstack([acc, M])
    return np.linalg.qr(M, mode="r")[: M.shape[1]]


def _solve(A, c, lo, hi):
    from scipy.optimize import lsq_linear

    if np.all(np.isinf(lo)) and np.all(np.isinf(hi)):
        return np.linalg.lstsq(A, c, rcond=None)[0]
    w = lsq_linear(A, c, bounds=(lo, hi), method="bvls" if A.shape[1] <= 300 else "trf",
                   tol=1e-12, max_iter=None).x
    return np.clip(w, lo, hi)


def _gram_solve(G, b, lo, hi):
    """The bounded LS of ``min w'Gw - 2 b'w`` through a Cholesky factor of G (operators never
    switched on, zero columns, are left at the bound nearest 0)."""
    from scipy.linalg import cho_factor, solve_triangular

    n = b.size
    w = np.clip(np.zeros(n), lo, hi)
    on = np.diag(G) > 0
    if not on.any():
        return w
    Ga = G[np.ix_(on, on)]
    jitter = 1e-12 * float(np.trace(Ga)) / int(on.sum())
    for _ in range(6):
        try:
            L, _ = cho_factor(Ga + jitter * np.eye(Ga.shape[0]), lower=True)
            break
        except np.linalg.LinAlgError:
            jitter *= 100.0
    else:
        raise SpecError("the regressors are degenerate; use fewer operators (K)", key="K")
    L = np.tril(L)
    c = solve_triangular(L, b[on], lower=True)
    w[on] = _solve(L.T, c, lo[on], hi[on])
    return w


def kp_fit_runs(model, us, ys, *, lower=None, upper=None, ridge: float = 0.0, fast: bool = False):
    """Fit ``model`` (a KPModel with its grid set) to the runs ``(us[r], ys[r])`` by stacked
    bounded least squares (module docstring); sets ``model.theta_``. Returns ``(model, rms)``,
    the RMS error over the finite training samples.

    ``fast``: solve through the Gram matrix ``sum R_r' R_r`` instead of the QR factor: a few
    times quicker (no LAPACK QR per run), at the normal equations' precision (the condition
    number squared): what the search over a thermal time constant needs, not a final fit.
    """
    if not (math.isfinite(ridge) and ridge >= 0):
        raise SpecError(f"ridge must be a finite number >= 0, got {ridge!r}", key="ridge")
    K = int(model.K)
    n_ops = model.n_operators
    iu = np.triu_indices(K)
    lo = np.full(n_ops, -np.inf) if lower is None else np.asarray(lower, dtype=float)[iu]
    hi = np.full(n_ops, np.inf) if upper is None else np.asarray(upper, dtype=float)[iu]
    acc, G, b, yy, n_used = None, np.zeros((n_ops, n_ops)), np.zeros(n_ops), 0.0, 0
    for u, y in zip(us, ys):
        u = np.ascontiguousarray(u, dtype=float)
        y = np.ascontiguousarray(y, dtype=float)
        ok = np.isfinite(u) & np.isfinite(y)
        if not ok.any():
            continue
        R, t = model.regressors(u)[ok], y[ok]
        n_used += int(ok.sum())
        if fast:
            G += R.T @ R
            b += R.T @ t
            yy += float(t @ t)
        else:
            acc = _fold(acc, R, t)
    if n_used == 0:
        raise SpecError("no finite (input, output) samples to fit", key="y")
    pen = np.eye(n_ops)[1:]  # the ridge spares theta_00, the output's offset
    if fast:
        w = _gram_solve(G + ridge * (pen.T @ pen), b, lo, hi)
        rss = max(yy - 2.0 * float(b @ w) + float(w @ G @ w), 0.0)
    else:
        if ridge > 0:
            acc = _fold(acc, math.sqrt(ridge) * pen, np.zeros(n_ops - 1))
        A, c = acc[:n_ops, :n_ops], acc[:n_ops, n_ops]
        w = _solve(A, c, lo, hi)
        # |R w - y|^2 = |A w - c|^2 + (the part of y outside the span of R)^2, less the ridge term
        tail = float(np.sum(acc[n_ops:, n_ops] ** 2))
        rss = max(float(np.sum((A @ w - c) ** 2)) + tail - ridge * float(w[1:] @ w[1:]), 0.0)
    theta = np.zeros((K, K))
    theta[iu] = w
    model.set_weights(theta)
    model.reset()
    return model, math.sqrt(rss / n_used)


def glomap_fit_runs(model, xs, ys, *, ridge: float = 0.0):
    """Offline GLO-MAP fit on the concatenated runs (the network has no memory)."""
    model.fit(np.concatenate([np.asarray(x, dtype=float) for x in xs]),
              np.concatenate([np.asarray(y, dtype=float) for y in ys]), ridge=ridge)
    return model


def adapt_runs(model, us, ys, dt: float, *, gamma: float | None = None, gain: float | None = None,
               lower=None, upper=None) -> list[np.ndarray]:
    """Run the adaptive law over the runs in order from the initial weights (memory reset at
    each run's start); returns each run's a-priori errors. KP takes ``gamma`` and projection
    bounds, GLO-MAP ``gain``. The model's memory is reset at the end."""
    model.init_weights()
    errors = []
    for u, y in zip(us, ys):
        model.reset()
        if gamma is not None:
            errors.append(model.adapt(u, y, dt, gamma, lower, upper))
        else:
            errors.append(model.adapt(u, y, dt, gain))
    model.reset()
    return errors
