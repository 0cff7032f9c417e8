"""The compiled closed loop (numba): blocks of steps of sensors, controller, safety and wire.

Private to :mod:`smaexp.compiled.executor`, which packs the Python components' parameters and state
into the arrays below and unpacks the rows. Every function repeats the floating-point
operations of the Python component it stands for, in the same order (no fastmath, no
reassociation; numba then emits the same IEEE operations and calls the same libm functions as
CPython's ``math``), so the rows are bit for bit those of :class:`smaexp.loop.steps.PythonSteps`:

- the sensors: :meth:`smaexp.plants.sensors.NoisySensor.read` (the normals pre-drawn by the
  caller from the sensor's own Generator, in the order the Python sensor draws them);
- the PID law: :meth:`smaexp.control.pid.PID.update` (voltage actuation);
- the safety checks: :meth:`smaexp.safety.Safety.check` (a trip is returned as a code, its
  record is made by the Python ``Safety`` itself from the same values);
- the inverse controllers: :mod:`smaexp.control.inverse` / ``inverse_glomap`` around the
  models' own compiled kernels (:mod:`smaexp.models._kernels`), the identification log
  (:class:`smaexp.control.inverse_base.IdentificationLog`) and the weight records;
- the wire's truth: :func:`smaexp.plants._wire_kernel.wire_step`.

Numba's on-disk cache of a function is not invalidated when a callee in another file changes:
:func:`smaexp.compiled.executor.check_cache` flushes this module's cache when any of the source
files it calls into has changed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..models._kernels import _glo_adapt_one, _glo_local, _glo_locate

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: a function called once per step (or more) that allocates nothing: compiled without numba's
#: reference counting (``_nrt=False``, a numba option since 0.4x that numba's own kernels use).
#: With it on, a function holding a call in one branch only (``if ...: x = f(...)``) keeps an
#: atomic increment and decrement of every array argument per call (numba's reference-count
#: pruning gives up on that shape): KP + PI's step paid some 300 ns a step for them. Nothing
#: else changes (the arrays belong to the caller); a function that allocates would not compile.
_STEP = dict(_JIT, _nrt=False)

# controller kinds
C_OPEN_V, C_PID_D, C_PID_T, C_KP, C_GLO, C_OPEN_DUTY, C_KPPI, C_BOUND, C_ORACLE = range(9)
# output rows (the buffer is (NCOL, capacity)): the plant's channels, then the command's
# (O_TFF..O_QD: KP + PI's feed-forward temperature and drive, its position PID's terms;
# O_ABOVE: bound_fastest_cooling's bound_above; O_VREC..O_RREC: a replay's recorded channels)
(O_D, O_T, O_DT, O_TT, O_CUR, O_XI, O_V, O_DUTY, O_P, O_I, O_DD, O_TC, O_PRED, O_ERR, O_RERR,
 O_TFF, O_VFF, O_QP, O_QI, O_QD, O_ABOVE, O_VREC, O_CREC, O_RREC) = range(24)
NCOL = 24
# sensor parameters (rows: 0 thermocouple, 1 LVDT)
N_G, N_REF, N_LAG, N_ALPHA, N_K, N_OFF, N_SIG, N_Q = range(8)
# PID parameters / state
Q_KP, Q_KI, Q_KD, Q_TAU, Q_LO, Q_HI = range(6)
R_P, R_I, R_D, R_OUT, R_YPREV, R_HASPREV, R_GAP, R_BUMP, R_HASBUMP = range(9)
# safety parameters (NaN = that interlock off) / state
(F_VMAX, F_TMAX, F_IMAX, F_PMAX, F_DMIN, F_DMAX, F_RLO, F_RHI, F_STUCK, F_STUCK_DV, F_JT,
 F_JD) = range(12)
(G_TRIP, G_CLAMPED, G_HASPREV, G_PT, G_PD, G_ST, G_SD, G_VT0, G_VT1, G_VD0, G_VD1) = range(11)
# trip codes (smaexp.compiled.executor.TRIPS says what each means)
(T_NONE, T_VNAN, T_TNAN, T_DNAN, T_RANGE, T_TMAX, T_DMAX, T_DMIN, T_IMAX, T_PMAX, T_TJUMP,
 T_DJUMP, T_TSTUCK, T_DSTUCK) = range(14)
# controller parameters / state
(A_ADAPT, A_GLO, A_GHI, A_TRACK, A_TLO, A_THI, A_EVERY, A_DTG, A_WIRE, A_GAIN, A_RGAIN, A_LEAD,
 A_TAU, A_HIB, A_RATE, A_COOL, A_VLO, A_VHI, A_VS) = range(19)
(B_TCL, B_NEXTW, B_TLAST, B_HASPREV, B_PD, B_PT, B_PR, B_DD, B_DT, B_DR, B_WB, B_V) = range(12)
# identification log state
L_W, L_INVW, L_TLAST = range(3)
# ends
E_NONE, E_INTERRUPT, E_TRIP, E_FULL = range(4)
_BRANCH_RATE = 0.2  # mm/s, as smaexp.control.inverse_glomap


@njit(**_STEP)
def sensor_read(sen, sy, j, x, dt, z, zi):
    """NoisySensor.read of sensor ``j`` (its alpha cached for this dt by the caller)."""
    g = sen[j, N_G]
    if g != 1.0:
        x = sen[j, N_REF] + g * (x - sen[j, N_REF])
    if sen[j, N_LAG] != 0.0:
        y = sy[j]
        y += sen[j, N_ALPHA] * (x - y)
        sy[j] = y
        x = y
    else:
        sy[j] = x
    i = zi[j]
    zi[j] = i + 1
    y = x * sen[j, N_K] + sen[j, N_OFF] + sen[j, N_SIG] * z[i]
    q = sen[j, N_Q]
    if q > 0.0:
        y = q * np.floor(y / q + 0.5)
    return y


@njit(**_STEP)
def pid_update(pp, ps, setpoint, measurement, dt):
    """PID.update (dt > 0, checked by the spec)."""
    e = setpoint - measurement
    if e - e != 0.0:
        ps[R_GAP] += dt
        return ps[R_OUT]
    lo = pp[Q_LO]
    hi = pp[Q_HI]
    p = pp[Q_KP] * e
    if ps[R_HASPREV] == 0.0:
        d = 0.0
        h = dt
    else:
        h = dt + ps[R_GAP]
        d_raw = pp[Q_KD] * (ps[R_YPREV] - measurement) / h
        tau = pp[Q_TAU]
        d = d_raw if tau == 0.0 else ps[R_D] + h / (tau + h) * (d_raw - ps[R_D])
    if ps[R_HASBUMP] != 0.0:
        i = ps[R_BUMP] - p - d
    else:
        i_old = ps[R_I]
        i = i_old + pp[Q_KI] * e * dt
        if i > i_old:
            cap = hi - p - d
            if cap > hi:
                cap = hi
            if i > cap:
                i = cap if cap > i_old else i_old
        elif i < i_old:
            cap = lo - p - d
            if cap < lo:
                cap = lo
            if i < cap:
                i = cap if cap < i_old else i_old
    u = p + i + d
    if u - u != 0.0:
        ps[R_GAP] += dt
        return ps[R_OUT]
    if u > hi:
        u = hi
    elif u < lo:
        u = lo
    ps[R_P] = p
    ps[R_I] = i
    ps[R_D] = d
    ps[R_OUT] = u
    ps[R_YPREV] = measurement
    ps[R_HASPREV] = 1.0
    ps[R_GAP] = 0.0
    ps[R_HASBUMP] = 0.0
    return u


@njit(**_STEP)
def _trip(trip, code, t, value):
    trip[0] = code
    trip[1] = t
    trip[2] = value
    return 0.0


@njit(inline="always", **_STEP)
def safety_check(sf, ss, trip, t, temp, disp, cur, voltage):
    """Safety.check for a plant with a ``current`` channel; a trip sets ``trip``, returns 0."""
    if ss[G_TRIP] != 0.0:
        return 0.0
    if not (voltage == voltage):
        return _trip(trip, T_VNAN, t, voltage)
    if voltage > sf[F_VMAX]:
        voltage = sf[F_VMAX]
        ss[G_CLAMPED] += 1.0
    elif voltage < 0.0:
        voltage = 0.0
    if not math.isfinite(temp):
        return _trip(trip, T_TNAN, t, temp)
    if not math.isfinite(disp):
        return _trip(trip, T_DNAN, t, disp)
    if sf[F_RLO] == sf[F_RLO] and not (sf[F_RLO] <= temp <= sf[F_RHI]):
        return _trip(trip, T_RANGE, t, temp)
    if temp > sf[F_TMAX]:
        return _trip(trip, T_TMAX, t, temp)
    if sf[F_DMAX] == sf[F_DMAX] and disp > sf[F_DMAX]:
        return _trip(trip, T_DMAX, t, disp)
    if sf[F_DMIN] == sf[F_DMIN] and disp < sf[F_DMIN]:
        return _trip(trip, T_DMIN, t, disp)
    if sf[F_IMAX] == sf[F_IMAX] and cur > sf[F_IMAX]:
        return _trip(trip, T_IMAX, t, cur)
    if sf[F_PMAX] == sf[F_PMAX] and cur * voltage > sf[F_PMAX]:
        return _trip(trip, T_PMAX, t, cur * voltage)
    if ss[G_HASPREV] != 0.0:
        jt = sf[F_JT]
        if jt == jt and abs(temp - ss[G_PT]) > jt:
            return _trip(trip, T_TJUMP, t, temp)
        jd = sf[F_JD]
        if jd == jd and abs(disp - ss[G_PD]) > jd:
            return _trip(trip, T_DJUMP, t, disp)
        if sf[F_STUCK] == sf[F_STUCK]:
            for ch in range(2):
                val = temp if ch == 0 else disp
                prev = ss[G_PT + ch]
                lo_i = G_VT0 + 2 * ch
                if val != prev:
                    ss[G_ST + ch] = t
                    ss[lo_i] = voltage
                    ss[lo_i + 1] = voltage
                else:
                    if voltage < ss[lo_i]:
                        ss[lo_i] = voltage
                    elif voltage > ss[lo_i + 1]:
                        ss[lo_i + 1] = voltage
                    if (t - ss[G_ST + ch] >= sf[F_STUCK]
                            and ss[lo_i + 1] - ss[lo_i] > sf[F_STUCK_DV]):
                        return _trip(trip, T_TSTUCK + ch, t, val)
    else:
        ss[G_ST] = t
        ss[G_SD] = t
        ss[G_VT0] = voltage
        ss[G_VT1] = voltage
        ss[G_VD0] = voltage
        ss[G_VD1] = voltage
        ss[G_HASPREV] = 1.0
    ss[G_PT] = temp
    ss[G_PD] = disp
    return voltage


@njit(**_STEP)
def _pairwise_leaf(a, lo, n):
    """numpy's ``DOUBLE_pairwise_sum`` of ``a[lo:lo + n]`` for n <= 128 (its unrolled part)."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0 = a[lo]; r1 = a[lo + 1]; r2 = a[lo + 2]; r3 = a[lo + 3]
    r4 = a[lo + 4]; r5 = a[lo + 5]; r6 = a[lo + 6]; r7 = a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]; r1 += a[lo + i + 1]; r2 += a[lo + i + 2]; r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]; r5 += a[lo + i + 5]; r6 += a[lo + i + 6]; r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


#: scratch that :func:`np_sum_pairwise` needs beyond its input: a stack of 128 (lo, n, expanded)
#: nodes and 128 partial sums, enough for any n below 2**60
PAIRWISE_SCRATCH = 4 * 128


@njit(**_STEP)
def np_sum_pairwise(a, lo, n, scratch):
    """numpy's pairwise summation of ``a[lo:lo + n]``: halves (the first a multiple of 8) down
    to blocks of at most 128, ``sum(first) + sum(second)``. Written with an explicit stack (a
    recursive function does not survive numba's cache) kept in ``scratch`` (at least
    :data:`PAIRWISE_SCRATCH` floats; node fields are integers, exact as floats)."""
    if n <= 128:
        return _pairwise_leaf(a, lo, n)
    V = 3 * 128  # the partial sums after the nodes
    top = 0
    nv = 0
    scratch[0] = lo
    scratch[1] = n
    scratch[2] = 0.0
    top = 1
    while top > 0:
        top -= 1
        b = 3 * top
        a_lo = int(scratch[b])
        a_n = int(scratch[b + 1])
        if a_n <= 128:
            scratch[V + nv] = _pairwise_leaf(a, a_lo, a_n)
            nv += 1
        elif scratch[b + 2] == 1.0:
            nv -= 1
            scratch[V + nv - 1] = scratch[V + nv - 1] + scratch[V + nv]
        else:
            n2 = a_n // 2
            n2 -= n2 % 8
            scratch[b + 2] = 1.0          # combine after both halves
            scratch[b + 3] = a_lo + n2    # second half, evaluated after the first
            scratch[b + 4] = a_n - n2
            scratch[b + 5] = 0.0
            scratch[b + 6] = a_lo
            scratch[b + 7] = n2
            scratch[b + 8] = 0.0
            top += 3
    return scratch[V]


@njit(**_STEP)
def kp_output(theta, kappa, flat):
    """KPMemory.output: ``float(np.sum(theta * kappa))``. ``flat``: scratch of K * K +
    :data:`PAIRWISE_SCRATCH` floats."""
    K = theta.shape[0]
    for i in range(K):
        for j in range(K):
            flat[i * K + j] = theta[i, j] * kappa[i, j]
    return np_sum_pairwise(flat, 0, K * K, flat[K * K:])


@njit(inline="always", **_STEP)
def log_add(lg, lgs, t, e, inside):
    """IdentificationLog.add (rows of ``lg``: sum e^2, count, and the same inside the window)."""
    if t > lgs[L_TLAST]:
        lgs[L_TLAST] = t
    if e - e != 0.0:
        return
    nb = lg.shape[1]
    k = int(t * lgs[L_INVW]) if t > 0.0 else 0
    while k >= nb:
        half = nb // 2
        for r in range(4):
            for i in range(half):
                lg[r, i] = lg[r, 2 * i] + lg[r, 2 * i + 1]
            for i in range(half, nb):
                lg[r, i] = 0.0
        lgs[L_W] *= 2.0
        lgs[L_INVW] = 1.0 / lgs[L_W]
        k = int(t * lgs[L_INVW])
    q = e * e
    lg[0, k] += q
    lg[1, k] += 1.0
    if inside:
        lg[2, k] += q
        lg[3, k] += 1.0


@njit(**_STEP)
def glo_predict1(x, netp, j, P, C, vals):
    """GloMapModel.predict of one sample (glo_predict's operations)."""
    if not np.isfinite(x):
        return np.nan
    m = P.shape[0]
    ne = int(netp[j, 2])
    l, xl = _glo_locate(x, netp[j, 0], netp[j, 1], ne)
    _glo_local(xl, P, netp[j, 3] != 0.0, vals)
    y = 0.0
    b = l * m
    for c in range(2 * m):
        y += C[b + c] * vals[c]
    return y


@njit(**_STEP)
def glo_fit1(x, y, netp, j, P, C, dt, gain, G, vals, upd):
    """GloMapModel.partial_fit with a scalar gain; returns its ``last_error_``."""
    return _glo_adapt_one(x, y, netp[j, 0], netp[j, 1], int(netp[j, 2]), P, netp[j, 3] != 0.0,
                          C, dt, gain, G, vals, upd)
