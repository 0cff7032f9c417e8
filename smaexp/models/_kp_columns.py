"""The KP memory's zero columns (:func:`zero_columns`), which the KP kernels' rows may skip
(:func:`row_span`, :func:`grow_columns`); used by :mod:`smaexp.models._kernels` and the
compiled loop's adaptive steps (:mod:`smaexp.compiled._loop_kp`). Private, as ``_kernels``."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, uint64

_U3, _U4 = np.uint64(3), np.uint64(4)
_STEP = dict(cache=True, nogil=True, _nrt=False)  # (as smaexp.models._kernels)


@njit(inline="always", **_STEP)
def row_span(i, K, J):
    """Where row i's loops run when its columns from ``J`` on are zero (all of them for J = K):
    (i, end of the four-at-a-time part of the whole row, end of the groups of four that reach
    a column below J, J). Element j >= i of the row goes to accumulator (j - i) % 4 in the
    whole row's groups of four and to the first one after them; skipping groups and
    remainder columns that are all at or past J leaves every accumulator its terms, so the
    sums are the whole row's (a zero kappa adds theta * 0 = +-0, which changes no sum that is
    not -0, and none is: they start at +0). The columns' condition: :func:`zero_columns`."""
    iu = uint64(i)
    Ku = uint64(K)
    Ju = uint64(J)
    full = iu + ((Ku - iu) // _U4) * _U4
    reach = iu + ((Ju - iu + _U3) // _U4) * _U4 if Ju > iu else iu
    return iu, full, min(full, reach), Ju


@njit(inline="always", **_STEP)
def grow_columns(rv, K, J):
    """The zero columns' start after a rising input whose ridges are ``rv``: the column after
    the last nonzero ``rv_j`` if that is at or past ``J``, else ``J``."""
    j = K - 1
    while j >= J:
        if rv[j] != 0.0:
            return j + 1
        j -= 1
    return J


@njit(**_STEP)
def zero_columns(kappa, theta, lower, upper, inv_a):
    """The first column ``J`` from which on every column of the memory is zero in a way its
    steps keep and its sums may skip (K if none is, or if the condition fails): every
    ``kappa_ij`` there is +0 (a step then leaves it +0: max(+0, rv_j) with rv_j = +-0 past
    the last nonzero ridge, min(+0, r) for r >= 0), every weight and bound there finite and not
    -0 (``theta_ij * 0`` is then +-0, which moves no sum, and an update ``theta + g * 0`` then
    clipped leaves the weight as it is), and ``inv_a`` finite and positive (no ridge is NaN).
    O(K^2): once per block, not per step."""
    K = kappa.shape[0]
    if not (inv_a > 0.0 and inv_a < np.inf):
        return K
    J = 0
    for j in range(K - 1, -1, -1):
        for i in range(j + 1):
            k = kappa[i, j]
            if k != 0.0 or math.copysign(1.0, k) < 0.0:
                J = j + 1
                break
        if J:
            break
    for j in range(J, K):
        for i in range(j + 1):
            for x in (theta[i, j], lower[i, j], upper[i, j]):
                if not np.isfinite(x) or (x == 0.0 and math.copysign(1.0, x) < 0.0):
                    return K
    return J
