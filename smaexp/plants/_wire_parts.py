"""The simulated wire's compiled parts: the arrays' layout, scalar helpers and the cold path.

Used by :mod:`smaexp.plants._wire_kernel` (the step and the drivers), which states the contract
(bit for bit the Python :class:`smaexp.plants.sma.SimulatedWire`) and guards numba's cache:
a change here flushes the cached step. ``par`` (``NPAR``) holds one wire's constants (indices
``P_*``), ``st`` (``NSTATE``) its state (``S_*``), ``mem`` the reversal stack; see the
kernel's docstring. The scalar helpers repeat :mod:`smaexp.plants.reversal_memory`,
:mod:`smaexp.plants.minor_curves` and ``loads.py``; the cold path (thresholds, load, reset,
events) ``SimulatedWire._set_load`` / ``reset`` and ``MartensiteHysteresis.reset``.
"""

from __future__ import annotations

import math

from numba import njit

from .faults import DEFAULT_STOP_MM
from .transformation import GRAVITY_M_S2

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: a function called once per step (or more) that allocates nothing: compiled without numba's
#: reference counting (``_nrt=False``; why: ``smaexp/compiled/_loop_kernel.py``, ``_STEP``)
_STEP = dict(_JIT, _nrt=False)
_PI = math.pi
_INF = math.inf

# -- par: constants ---------------------------------------------------------------------------
(P_CAP, P_LAT, P_HA0, P_HA1, P_RM, P_DR, P_VLO, P_VHI, P_PWM, P_VS, P_VS2, P_MAXD,
 P_AREA, P_LEN, P_CA, P_CM, P_AS0, P_AF0, P_MS0, P_MF0, P_STRAIN, P_EM, P_EA, P_ELASTIC,
 P_LOAD0, P_PRE, P_SPRING, P_RATE, P_B0, P_B1, P_KSH, P_AMB0, P_T0, P_MINOR) = range(34)
NPAR = 34

# -- st: state --------------------------------------------------------------------------------
(S_T, S_XI, S_U, S_DIR, S_K, S_BP, S_XP, S_TP, S_N, S_SHIFT, S_AS, S_AF, S_MS, S_MF, S_AH,
 S_AM, S_ZLO, S_ZHI, S_AMB, S_MASS, S_D0, S_D1, S_BROKEN, S_STOP, S_DISP, S_CUR, S_DUTY,
 S_CMIN, S_TA, S_TB, S_XS, S_MINOR, S_ZS, S_SH) = range(34)
NSTATE = 34
# S_CMIN: the current curve is a minor curve (window S_TA..S_TB with phase span S_ZS, from xi
# S_XS to S_XP) rather
# than the outer curve S_K, S_BP; S_MINOR: the wire has minor loops (P_MINOR); S_SH: sin(pi/2 S_ZS)
# of the current curve, which its fraction and slope divide by at every step (set with the
# curve, :func:`_set_chord`: the same expression, so the same bits as computing it each time)

#: event kinds of :func:`wire_event` (the truth-changing faults of ``smaexp.plants.faults``)
EV_LOAD, EV_AMBIENT, EV_BREAK = 0, 1, 2
#: output columns of :func:`wire_run`
O_DISP, O_T, O_CUR, O_XI, O_DUTY = range(5)
NOUT = 5
_EPS_T = 1e-9   # s, as smaexp.plants.sma


# ---------------------------------------------------------------------------------------------
# scalar helpers (LLVM inlines them)
# ---------------------------------------------------------------------------------------------

@njit(**_STEP)
def _br(heating, u, a_s, a_f, a_h, m_s, m_f, a_m):
    """Major branch H (heating) or C (cooling) at effective temperature u."""
    if heating:
        if u <= a_s:
            return 1.0
        if u >= a_f:
            return 0.0
        return 0.5 + 0.5 * math.cos(a_h * (u - a_s))
    if u >= m_s:
        return 0.0
    if u <= m_f:
        return 1.0
    return 0.5 + 0.5 * math.cos(a_m * (u - m_f))


@njit(**_STEP)
def _br_slope(heating, u, a_s, a_f, a_h, m_s, m_f, a_m):
    """dB/du of the major branch; zero in the flat regions."""
    if heating:
        if a_s < u < a_f:
            return -0.5 * a_h * math.sin(a_h * (u - a_s))
        return 0.0
    if m_f < u < m_s:
        return -0.5 * a_m * math.sin(a_m * (u - m_f))
    return 0.0


@njit(**_STEP)
def _gain(r):
    """minor_curves._gain."""
    return 1.0 if r >= 1.0 else (0.0 if r <= 0.0 else r * r)


@njit(**_STEP)
def _chord(heating, ts, xs, tp, xp, xq, minor, a_s, a_f, a_h, m_s, m_f, a_m):
    """MartensiteHysteresis._curve: (cmin, k, bp, ta, tb, zs) of the curve from (ts, xs)
    towards (tp, xp), ``xq`` the fraction below the target: a minor curve
    (minor_curves.minor_window) or the outer one, xp + k (B(u) - bp)."""
    if minor and abs(ts) < _INF:
        if heating:
            g = _gain((xs - xp) / (1.0 - xp) if xp < 1.0 else 1.0)
            ge = _gain((xq - xp) / xq if xq > 0.0 else 1.0)
            te = (tp if tp < m_s else m_s) if ge >= 1.0 else tp - (ge * (tp - m_s) if tp > m_s else 0.0)
            tb = min(tp, te + g * (a_f - te) if a_f > te else te)
            ta = ts + (g * (a_s - ts) if a_s > ts else 0.0)
            if not ta < tb:
                ta = ts + 0.5 * (tb - ts)
            if not tb > ta:
                tb = ta
            width = a_f - a_s
        else:
            g = _gain((xp - xs) / xp if xp > 0.0 else 1.0)
            ge = _gain((xp - xq) / (1.0 - xq) if xq < 1.0 else 1.0)
            te = (tp if tp > a_s else a_s) if ge >= 1.0 else tp + (ge * (a_s - tp) if a_s > tp else 0.0)
            tb = max(tp, te - g * (te - m_f) if te > m_f else te)
            ta = ts - (g * (ts - m_s) if ts > m_s else 0.0)
            if not ta > tb:
                ta = ts - 0.5 * (ts - tb)
            if not tb < ta:
                tb = ta
            width = m_s - m_f
        z = abs(tb - ta) / width
        return 1.0, 0.0, 0.0, ta, tb, (z if z < 1.0 else 1.0)
    bp = _br(heating, tp, a_s, a_f, a_h, m_s, m_f, a_m)
    d = _br(heating, ts, a_s, a_f, a_h, m_s, m_f, a_m) - bp
    k = (xs - xp) / d if d != 0.0 else 0.0
    return 0.0, k, bp, 0.0, 0.0, 0.0


@njit(**_STEP)
def _mfrac(heating, u, ta, tb, zs, xs, xp):
    """minor_curves.minor_fraction."""
    return _mfrac_sh(heating, u, ta, tb, zs, math.sin(0.5 * _PI * zs), xs, xp)


@njit(**_STEP)
def _mfrac_sh(heating, u, ta, tb, zs, sh, xs, xp):
    """:func:`_mfrac` with ``sh = sin(pi/2 zs)`` given (the current curve's ``S_SH``)."""
    d = tb - ta
    if d == 0.0:
        return xp if ((u >= ta) if heating else (u <= ta)) else xs
    z = (u - ta) / d
    if z <= 0.0:
        return xs
    if z >= 1.0:
        return xp
    h = 0.5 * _PI * zs
    q = math.sin(h * z) / sh
    return xs + (xp - xs) * (q * q)


@njit(**_STEP)
def _mslope(u, ta, tb, zs, xs, xp):
    """minor_curves.minor_slope."""
    return _mslope_sh(u, ta, tb, zs, math.sin(0.5 * _PI * zs), xs, xp)


@njit(**_STEP)
def _mslope_sh(u, ta, tb, zs, sh, xs, xp):
    """:func:`_mslope` with ``sh = sin(pi/2 zs)`` given (the current curve's ``S_SH``)."""
    d = tb - ta
    if d == 0.0:
        return 0.0
    z = (u - ta) / d
    if z <= 0.0 or z >= 1.0:
        return 0.0
    h = 0.5 * _PI * zs
    return (xp - xs) * h * math.sin(2.0 * h * z) / (sh * sh * d)


@njit(**_STEP)
def _set_chord(st, heating, ts, xs, tp, xp, xq):
    """The current curve (S_CMIN, S_K, S_BP, S_TA, S_TB, S_ZS and S_SH) from (ts, xs) towards
    (tp, xp), :func:`_chord` of the state's thresholds."""
    st[S_CMIN], st[S_K], st[S_BP], st[S_TA], st[S_TB], st[S_ZS] = _chord(
        heating, ts, xs, tp, xp, xq, st[S_MINOR] != 0.0,
        st[S_AS], st[S_AF], st[S_AH], st[S_MS], st[S_MF], st[S_AM])
    st[S_SH] = math.sin(0.5 * _PI * st[S_ZS])


@njit(**_STEP)
def _y_spring(d0, d1, rate, b0, b1, xi):
    """SpringLoad.displacement."""
    return (d0 + d1 * xi) / (1.0 + rate * (b0 + b1 * xi))


@njit(**_STEP)
def _dy_spring(d0, d1, rate, b0, b1, xi):
    """SpringLoad.slope."""
    n = d0 + d1 * xi
    d = 1.0 + rate * (b0 + b1 * xi)
    return (d1 * d - n * rate * b1) / (d * d)


# ---------------------------------------------------------------------------------------------
# cold path: thresholds, load, reset, events
# ---------------------------------------------------------------------------------------------

@njit(**_STEP)
def _set_curve(st, mem):
    n = int(st[S_N])
    tp = mem[n - 2, 0]
    xp = mem[n - 2, 1]
    ts = mem[n - 1, 0]
    heating = tp > ts
    st[S_DIR] = 1.0 if heating else -1.0
    xq = mem[n - 3, 1] if n > 2 else 0.0
    _set_chord(st, heating, ts, mem[n - 1, 1], tp, xp, xq)
    st[S_XS] = mem[n - 1, 1]
    st[S_XP] = xp
    st[S_TP] = tp


@njit(**_STEP)
def _set_thresholds(par, st, stress):
    """MartensiteHysteresis._set_thresholds (TransformationParams.shifted)."""
    da = stress / par[P_CA]
    dm = stress / par[P_CM]
    as_c = par[P_AS0] + da
    af_c = par[P_AF0] + da
    ms_c = par[P_MS0] + dm
    mf_c = par[P_MF0] + dm
    shift = stress / par[P_CM]
    st[S_SHIFT] = shift
    st[S_AS] = as_c - shift
    st[S_AF] = af_c - shift
    st[S_MS] = ms_c - shift
    st[S_MF] = mf_c - shift
    st[S_AH] = _PI / (st[S_AF] - st[S_AS])
    st[S_AM] = _PI / (st[S_MS] - st[S_MF])
    st[S_ZLO] = min(st[S_MF], st[S_AS])
    st[S_ZHI] = max(st[S_MS], st[S_AF])


@njit(**_STEP)
def _stretch(par, force_n, xi):
    """transformation.elastic_stretch_mm."""
    if par[P_ELASTIC] == 0.0:
        return 0.0
    compliance = xi / (par[P_EM] * 1e9) + (1.0 - xi) / (par[P_EA] * 1e9)
    return force_n * par[P_LEN] * compliance / par[P_AREA]


@njit(**_STEP)
def _set_load(par, st, mem, mass_g):
    """SimulatedWire._set_load: stress, thresholds and (d0, d1) of a hanging mass (+ spring)."""
    st[S_MASS] = mass_g
    pre = par[P_PRE]
    stress = (mass_g * 1e-3 * GRAVITY_M_S2 + pre) / par[P_AREA] * 1e-6
    _set_thresholds(par, st, stress)
    _set_curve(st, mem)
    force = mass_g * 1e-3 * GRAVITY_M_S2 + pre
    zero = par[P_LOAD0] * 1e-3 * GRAVITY_M_S2 + pre
    full = par[P_LEN] * par[P_STRAIN]
    el_m = _stretch(par, force, 1.0)
    el_a = _stretch(par, force, 0.0)
    el_zero = _stretch(par, zero, 1.0)
    st[S_D0] = full - el_a + el_zero
    st[S_D1] = -full - el_m + el_a


@njit(**_STEP)
def _memory_reset(st, mem, temperature_c):
    """MartensiteHysteresis.reset: a fresh stack, the state on the major heating branch."""
    mem[0, 0] = _INF
    mem[0, 1] = 0.0
    mem[1, 0] = -_INF
    mem[1, 1] = 1.0
    st[S_N] = 2.0
    u = temperature_c - st[S_SHIFT]
    st[S_U] = u
    _set_curve(st, mem)
    as_c = st[S_AS]
    af_c = st[S_AF]
    if u <= as_c:
        xi = 1.0
    elif u >= af_c:
        xi = 0.0
    else:
        xi = 0.5 + 0.5 * math.cos(_PI * (u - as_c) / (af_c - as_c))
    st[S_XI] = xi
    return xi


@njit(**_STEP)
def _spring_reset_u(par, st, target):
    """SpringLoad.reset_effective (bisection on the major heating branch)."""
    k_sh = par[P_KSH]
    d0, d1, rate, b0, b1 = st[S_D0], st[S_D1], par[P_RATE], par[P_B0], par[P_B1]
    as_u = st[S_AS]
    af_u = st[S_AF]
    lo = target - k_sh * _y_spring(d0, d1, rate, b0, b1, 0.0)
    hi = target - k_sh * _y_spring(d0, d1, rate, b0, b1, 1.0)
    if hi <= as_u:
        return hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if mid <= as_u:
            xi = 1.0
        elif mid >= af_u:
            xi = 0.0
        else:
            xi = 0.5 + 0.5 * math.cos(_PI * (mid - as_u) / (af_u - as_u))
        if mid - target + k_sh * _y_spring(d0, d1, rate, b0, b1, xi) > 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@njit(**_STEP)
def wire_reset(par, st, mem):
    """SimulatedWire.reset: the wire at rest at its initial temperature under its initial load."""
    st[S_AMB] = par[P_AMB0]
    st[S_MINOR] = par[P_MINOR]
    t0 = par[P_T0]
    st[S_BROKEN] = 0.0
    st[S_STOP] = DEFAULT_STOP_MM
    mem[0, 0] = _INF
    mem[0, 1] = 0.0
    mem[1, 0] = -_INF
    mem[1, 1] = 1.0
    st[S_N] = 2.0
    _set_load(par, st, mem, par[P_LOAD0])
    if par[P_SPRING] == 0.0:
        xi = _memory_reset(st, mem, t0)
        disp = st[S_D0] + st[S_D1] * xi
    else:
        u0 = _spring_reset_u(par, st, t0 - st[S_SHIFT])
        xi = _memory_reset(st, mem, u0 + st[S_SHIFT])
        disp = _y_spring(st[S_D0], st[S_D1], par[P_RATE], par[P_B0], par[P_B1], xi)
    st[S_T] = t0
    st[S_DISP] = disp
    st[S_CUR] = 0.0
    st[S_DUTY] = 0.0


@njit(**_STEP)
def wire_event(par, st, mem, kind, value):
    """A truth fault: EV_LOAD (mass g), EV_AMBIENT (deg C), EV_BREAK (stop position mm)."""
    if kind == EV_LOAD:
        _set_load(par, st, mem, value)
    elif kind == EV_AMBIENT:
        st[S_AMB] = value
    elif kind == EV_BREAK:
        st[S_BROKEN] = 1.0
        st[S_STOP] = value
