"""The perfect-inverse oracle's command inside the compiled loop (numba).

Private to :mod:`smaexp.compiled._loop_block` (the controller kind ``C_ORACLE``); packed by
:mod:`smaexp.compiled.pack`. :func:`oracle_command` is
:meth:`smaexp.control.oracle.OracleInverseController.step` up to its clip: the thermocouple's
settled reading (:meth:`~smaexp.control.oracle.WireTruth.reading_for`) of the temperature at
which the wire's true hysteresis, from its present state, reaches the reference
(:meth:`~smaexp.plants.reversal_memory.MartensiteHysteresis.temperature_for`, walking the
curves of ``_segments``: a minor curve, ``transformation.minor_loops``, through the kernel's
window ``_chord`` and :func:`_minor_temperature`, else the outer curve). It reads the
compiled wire's own state (``st``, and the stack of
reversal points ``mem``, :mod:`smaexp.plants._wire_kernel`), which is the Python plant's bit
for bit, with the same operations in the same order; Python's ``min``/``max`` are written out
as they pick (the first argument unless the second is strictly beyond it).

``op`` (float64): the displacement map ``d = d0 + d1 xi`` at the (constant: no faults) load,
and the thermocouple's coupling, gain error, offset and the ambient it settles about.
"""

from __future__ import annotations

import math

from numba import njit

from ..plants._wire_kernel import (S_AF, S_AH, S_AM, S_AS, S_DIR, S_MF, S_MS, S_N, S_SHIFT, S_U,
                                   S_XI, _br)
from ..plants._wire_parts import _INF, S_MINOR, _chord

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: a function called once per step (or more) that allocates nothing: compiled without numba's
#: reference counting (``_nrt=False``; why: ``smaexp/compiled/_loop_kernel.py``, ``_STEP``)
_STEP = dict(_JIT, _nrt=False)

(K_D0, K_D1, K_IDENT, K_COUPLING, K_GAIN, K_OFFSET, K_AMB) = range(7)
NK = 7


@njit(**_STEP)
def _minor_temperature(x, ta, tb, zs, xs, xp):
    """minor_curves.minor_temperature."""
    if tb == ta:
        return ta
    h = 0.5 * math.pi * zs
    f = (x - xs) / (xp - xs)
    if 0.0 > f:
        f = 0.0
    if 1.0 < f:
        f = 1.0
    q = math.sqrt(f) * math.sin(h)
    if 1.0 < q:
        q = 1.0
    return ta + (tb - ta) * (math.asin(q) / h)


@njit(**_STEP)
def _temperature_for(st, mem, xi_target):
    """MartensiteHysteresis.temperature_for."""
    x = xi_target
    if 0.0 > x:
        x = 0.0
    if 1.0 < x:
        x = 1.0
    xi0 = st[S_XI]
    shift = st[S_SHIFT]
    if x == xi0 or x != x:
        return st[S_U] + shift
    heating = x < xi0
    a_s, a_f, a_h, m_s, m_f, a_m = st[S_AS], st[S_AF], st[S_AH], st[S_MS], st[S_MF], st[S_AM]
    start = st[S_U]
    n = int(st[S_N])
    if heating == (st[S_DIR] > 0):
        i = n - 1
        top_t = mem[i, 0]
        top_x = mem[i, 1]
    else:  # a reversal: the new curve starts here and heads back to the stack top
        i = n
        top_t = st[S_U]
        top_x = st[S_XI]
    minor = st[S_MINOR] != 0.0
    while i >= 1:
        us = top_t
        xs = top_x
        tp = mem[i - 1, 0]
        xp = mem[i - 1, 1]
        xq = mem[i - 2, 1] if i > 1 else 0.0
        i -= 2
        if i >= 0:
            top_t = mem[i, 0]
            top_x = mem[i, 1]
        if (x < xp) if heating else (x > xp):
            start = tp  # not reached on this curve: continue on the outer one
            continue
        if xs == xp:  # flat: reached where the curve starts
            return start + shift
        if minor and abs(us) < _INF:
            _, _, _, ta, tb, zs = _chord(heating, us, xs, tp, xp, xq, True,
                                         a_s, a_f, a_h, m_s, m_f, a_m)
            u = _minor_temperature(x, ta, tb, zs, xs, xp)
        else:
            bp = _br(heating, tp, a_s, a_f, a_h, m_s, m_f, a_m)
            d = _br(heating, us, a_s, a_f, a_h, m_s, m_f, a_m) - bp
            if d == 0.0:
                return start + shift
            b = bp + (x - xp) * d / (xs - xp)
            c = 2.0 * b - 1.0
            if -1.0 > c:
                c = -1.0
            if 1.0 < c:
                c = 1.0
            if heating:
                u = a_s + math.acos(c) / a_h
            else:
                u = m_f + math.acos(c) / a_m
        if heating:
            if start > u:
                u = start
        elif start < u:
            u = start
        return u + shift
    return math.nan  # unreachable (Python asserts): xi_target in [0, 1] is on the major curve


@njit(**_STEP)
def oracle_command(op, st, mem, reference):
    """WireTruth.reading_for(WireTruth.temperature_for(reference)), before the clip."""
    tf = _temperature_for(st, mem, (reference - op[K_D0]) / op[K_D1])
    if op[K_IDENT] != 0.0:
        return tf
    c = op[K_COUPLING]
    amb = op[K_AMB]
    s = tf if c == 1.0 else amb + c * (tf - amb)
    return s * (1.0 + op[K_GAIN]) + op[K_OFFSET]
