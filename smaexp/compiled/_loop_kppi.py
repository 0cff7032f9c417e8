"""KP + PI's step inside the compiled loop (numba): the feed-forward, the position PID, the gap.

Private to :mod:`smaexp.compiled._loop_block` (which calls :func:`kppi_step` for the controller
kind ``C_KPPI``, after the model's step ``_kp_model``); packed by :mod:`smaexp.compiled.pack`. Each function repeats the
floating-point operations of :class:`smaexp.control.kp_pi.InverseKPPIController` (``step``,
``_drive_ff``, ``_hold_drive``) and :class:`smaexp.control.gap.GapSupervisor` (``step`` and
its helpers) in their order, around the inverse KP model's steps (:mod:`smaexp.compiled._loop_kp`).
Python's int factors (the supervisor's ``direction``, ``sign`` and ``latch``) are floats here:
an int times a float is the float product of the int's exact value, so nothing changes.

Arrays (float64): ``hp`` the parameters (``H_*``), ``hs`` the state (``J_*``) of the
controller and its supervisor; ``qp``/``qs`` the position PID's as ``pp``/``ps`` are the inner
temperature PID's (layouts ``Q_*``/``R_*`` of :mod:`smaexp.compiled._loop_kernel`); the position
PID's output limits ``qp[Q_LO]``, ``qp[Q_HI]`` (and the cascade's inner ones) move every
step, as ``PID.set_limits`` moves them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._loop_kernel import (A_ADAPT, A_THI, A_TLO, A_WIRE, B_HASPREV, B_NEXTW, B_TCL, B_TLAST, B_V,
                           C_KPPI, O_PRED, O_QD, O_QI, O_QP, O_TC, O_TFF, O_VFF, Q_HI, Q_LO,
                           R_D, R_GAP, R_HASBUMP, R_HASPREV, R_I, R_OUT, R_P, R_YPREV, pid_update)
from ._loop_kp import _kp_probe, _kp_probe_sums, _kp_step, _record

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: a function called once per step (or more) that allocates nothing: compiled without numba's
#: reference counting (``_nrt=False``; why: ``smaexp/compiled/_loop_kernel.py``, ``_STEP``)
_STEP = dict(_JIT, _nrt=False)

# parameters
(H_CASCADE, H_FFGAIN, H_FADE, H_ANTIC, H_SCALE, H_HBGAIN, H_HBLEAD, H_HBAMB, H_RTAU, H_VMIN,
 H_VMAX, H_TPVMIN, H_TPVMAX, H_GRID, H_TAU, H_R, H_C, H_GRTAU, H_GJUMP, H_GQUIET, H_GMOVED,
 H_GLATCH) = range(22)
NH = 22
# state: the controller's rate filter, then the supervisor's
(J_TFFPREV, J_DTFF, J_RELEASED, J_RPREV, J_RD, J_RDD, J_QUIET, J_LATCH, J_LATCHD,
 J_LATCHEND) = range(10)
NJ = 10

@njit(inline="always", **_STEP)
def _drive_ff(hp, hs, T, dt):
    """InverseKPPIController._drive_ff."""
    if hp[H_HBGAIN] == 0.0:
        return 0.0
    prev = hs[J_TFFPREV]
    if hp[H_HBLEAD] != 0.0 and prev == prev:
        hs[J_DTFF] += dt / (hp[H_RTAU] + dt) * ((T - prev) / dt - hs[J_DTFF])
    hs[J_TFFPREV] = T
    u = hp[H_HBGAIN] * (T - hp[H_HBAMB]) + hp[H_HBLEAD] * hs[J_DTFF]
    return math.sqrt(u) if u > 0.0 else 0.0


@njit(inline="always", **_STEP)
def _pid_reset(qp, qs):
    """PID.reset() (no bumpless output): the output min(max(0.0, lo), hi) as Python's max/min
    pick it (the first argument unless the second is strictly beyond it)."""
    qs[R_P] = 0.0
    qs[R_D] = 0.0
    qs[R_I] = 0.0
    qs[R_HASPREV] = 0.0
    qs[R_YPREV] = 0.0
    qs[R_GAP] = 0.0
    qs[R_HASBUMP] = 0.0
    u = 0.0
    if qp[Q_LO] > u:
        u = qp[Q_LO]
    if qp[Q_HI] < u:
        u = qp[Q_HI]
    qs[R_OUT] = u


@njit(**_STEP)
def _far_side(cp, cs, hp, d, direction, theta, grid, inv_a, kid, sid, kcmd, scmd, rv, kc):
    """GapSupervisor._far_side: the command memory takes the identification memory's state and
    steps to ``d + direction * grid_step``. With ``command_history: wire`` the memory is probed
    (not written; ``cs[B_V]`` keeps its last input for the sync, as the model's command does);
    with ``reference`` it is really overwritten, as in Python."""
    u = d + direction * hp[H_GRID]
    if cp[A_WIRE] != 0.0:
        cs[B_V] = u
        cs[B_HASPREV] = 1.0
        if cp[A_ADAPT] == 0.0:
            return _kp_probe_sums(kid, theta, grid, inv_a, sid[0], u, rv, kc)
        return _kp_probe(kid, theta, grid, inv_a, sid[0], u, rv)
    K = kid.shape[0]
    for i in range(K):
        for j in range(K):
            kcmd[i, j] = kid[i, j]
    scmd[0] = sid[0]
    return _kp_step(kcmd, theta, grid, inv_a, scmd, u, rv)


# inlined into kppi_step (IR level): called every step, its call alone was some 40 ns of the
# step's ~420 (kppi_step in one process, 120 s of recorded inputs, min of 7: 425 -> 383 ns)
@njit(inline="always", **_STEP)
def _gap_step(cp, cs, hp, hs, t, r, d, T, dt, theta, grid, inv_a, kid, sid, kcmd, scmd, rv, kc):
    """GapSupervisor.step: the drive (V) while the supervisor acts, NaN otherwise."""
    hs[J_RELEASED] = 0.0
    # _reference_rates
    prev = hs[J_RPREV]
    hs[J_RPREV] = r
    if not (prev != prev or r != r):
        raw = (r - prev) / dt
        if abs(raw) > hp[H_GJUMP]:
            hs[J_RD] = 0.0
            hs[J_RDD] = 0.0
            hs[J_QUIET] = t + hp[H_GQUIET]
        else:
            alpha = dt / (hp[H_GRTAU] + dt)
            rd_old = hs[J_RD]
            hs[J_RD] += alpha * (raw - rd_old)
            hs[J_RDD] += alpha * ((hs[J_RD] - rd_old) / dt - hs[J_RDD])
    # _maybe_latch
    if hs[J_LATCH] == 0.0:
        rd = hs[J_RD]
        rdd = hs[J_RDD]
        if not (rd * rdd >= 0.0 or t < hs[J_QUIET]):
            t_turn = -rd / rdd
            if not t_turn > hp[H_GLATCH]:
                direction = -1.0 if rd > 0.0 else 1.0
                # _gap_time
                far = _far_side(cp, cs, hp, d, direction, theta, grid, inv_a, kid, sid, kcmd,
                                scmd, rv, kc)
                amb = hp[H_HBAMB]
                if direction < 0.0:
                    if not (far < T and far > amb):
                        gt = 0.0
                    else:
                        gt = hp[H_TAU] * math.log((T - amb) / (far - amb))
                elif not far > T:
                    gt = 0.0
                else:
                    gain = hp[H_VMAX] * hp[H_VMAX] / hp[H_R] - hp[H_C] / hp[H_TAU] * (T - amb)
                    gt = hp[H_C] * (far - T) / gain if gain > 0.0 else math.inf
                if t_turn <= 0.5 * hp[H_SCALE] * gt:
                    hs[J_LATCH] = direction
                    hs[J_LATCHD] = d
                    hs[J_LATCHEND] = t + hp[H_GLATCH]
    latch = hs[J_LATCH]
    if latch == 0.0:
        return np.nan
    # _crossing
    sign = 1.0 if latch > 0.0 else -1.0
    if latch == sign:
        v = hp[H_VMIN] if sign < 0.0 else hp[H_VMAX]
        if (d - hs[J_LATCHD]) * sign > hp[H_GMOVED]:
            hs[J_LATCH] = 2.0 * sign
    else:  # InverseKPPIController._hold_drive
        u = hp[H_HBGAIN] * (T - hp[H_HBAMB])
        v = math.sqrt(u) if u > 0.0 else 0.0
    rd = hs[J_RD]
    wrong = rd * sign < 0.0 and rd * hs[J_RDD] >= 0.0
    arrived = latch != sign and (r - d) * sign >= 0.0
    if arrived or wrong or t > hs[J_LATCHEND]:
        hs[J_LATCH] = 0.0
        hs[J_RELEASED] = 1.0
    return v


@njit(**_STEP)
def kppi_step(cp, cs, hp, hs, qp, qs, pp, ps, t, r, d, T, dt, tff, theta, grid, inv_a, kid, sid,
              kcmd, scmd, rv, kc, wt, wrows, wn, out, o):
    """InverseKPPIController.step after its model's step: ``tff`` the inverse KP model's
    temperature (``_kp_model``, which the caller runs first and whose prediction and error it
    has stored in ``out[O_PRED, o]`` and ``out[O_ERR, o]``). Returns the drive (V); the other
    channels into ``out[:, o]``.

    At most 30 arguments, and so must the caller's call be: Python compiles a call with more
    (``STACK_USE_GUARANTEE``) as ``f(*args)``, which numba cannot inline and takes through a
    tuple of every argument. With the model's step inside, this function took 32 and its call
    alone cost some 140 ns a step (measured: the same stripped body called with 32 arguments
    139 ns, with 30 4 ns); ``tests/test_compiled_calls.py`` checks every call in the kernels."""
    pred = out[O_PRED, o]
    cs[B_V] = r  # the command memory's last input (the sync rebuilds the memory from it)
    cs[B_HASPREV] = 1.0
    if tff - tff != 0.0:  # _clip_cmd
        tff = cs[B_TCL]
    else:
        if tff < cp[A_TLO]:
            tff = cp[A_TLO]
        elif tff > cp[A_THI]:
            tff = cp[A_THI]
        cs[B_TCL] = tff
    vmin = hp[H_VMIN]
    vmax = hp[H_VMAX]
    if hp[H_CASCADE] != 0.0:
        qp[Q_LO] = cp[A_TLO] - tff
        qp[Q_HI] = cp[A_THI] - tff
        tc = tff + pid_update(qp, qs, r, d, dt)
        vff = _drive_ff(hp, hs, tc, dt)
        pp[Q_LO] = hp[H_TPVMIN] - vff
        pp[Q_HI] = hp[H_TPVMAX] - vff
        v = vff + pid_update(pp, ps, tc, T, dt)
    else:
        tc = tff
        vff = hp[H_FFGAIN] * _drive_ff(hp, hs, tff, dt)
        fade = hp[H_FADE]
        if fade > 0.0:
            w = 1.0 - abs(r - d) / fade
            vff = vff * w if w > 0.0 else 0.0
        qp[Q_LO] = vmin - vff
        qp[Q_HI] = vmax - vff
        v = np.nan
        if hp[H_ANTIC] != 0.0:
            v = _gap_step(cp, cs, hp, hs, t, r, d, T, dt, theta, grid, inv_a, kid, sid, kcmd,
                          scmd, rv, kc)
        if hs[J_RELEASED] != 0.0:
            _pid_reset(qp, qs)  # the feed-forward carries the new branch's drive
        if v == v:
            v = vmin if v < vmin else (vmax if v > vmax else v)
        else:
            v = vff + pid_update(qp, qs, r, d, dt)
            v = vmin if v < vmin else (vmax if v > vmax else v)
    cs[B_TLAST] = t
    if t >= cs[B_NEXTW] - 1e-9:
        _record(cs, cp, t, pred, theta, rv, rv, rv, C_KPPI, wt, wrows, wn)
    out[O_TC, o] = tc
    out[O_TFF, o] = tff
    out[O_VFF, o] = vff
    out[O_QP, o] = qs[R_P]
    out[O_QI, o] = qs[R_I]
    out[O_QD, o] = qs[R_D]
    return v
