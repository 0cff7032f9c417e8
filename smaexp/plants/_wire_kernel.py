"""The simulated wire's truth compiled with numba: heat balance, martensite memory, load, drive.

Bit for bit the same numbers as :class:`smaexp.plants.sma.SimulatedWire` (its truth channels
``temperature_true``, ``displacement_true``, ``current``, ``martensite_fraction``, and the
``duty`` a PWM wire records with each command),
because every function here repeats the Python plant's floating-point operations in the same
order: the exponential integrator of eqs (30)-(33) (``thermal.py``), the martensite memory with
wiping-out and minor loops (``reversal_memory.py``), the spring's implicit step (``loads.py``) and the drive
(``actuators.py``). No fastmath (numba then emits the same IEEE operations and calls the same
libm ``exp``/``cos``/``sin`` as CPython's ``math``); ``error_model="numpy"`` only drops the
division-by-zero checks, and no division here can have a zero divisor on a valid wire (the
Python plant guards the same ones). The sensors (noise, lag, quantization) and sensor faults
stay out: they are not the wire's physics, and an open-loop fit treats the LVDT offset as a
parameter.

Arrays, all float64 and C-contiguous:

- ``par`` (``NPAR``): constants of one wire, built by ``smaexp.plants.wire_sim.pack`` from a
  ``SimulatedWire``; indices ``P_*``.
- ``st`` (``NSTATE``): the state; indices ``S_*``. After :func:`wire_reset` or
  :func:`wire_step` it holds the outputs ``S_DISP`` (mm, true displacement), ``S_T`` (deg C),
  ``S_CUR`` (A), ``S_XI``, ``S_DUTY`` (the PWM switch's duty for the command, as
  ``SimulatedWire.drive`` records it; 0 for a voltage drive).
- ``mem`` (``(capacity, 2)``): the memory's stack of reversal points (effective temperature,
  xi), bottom first, ``int(st[S_N])`` rows in use (two virtual end points included). A push
  beyond the capacity raises ``IndexError`` (the depth stays small in practice: 19 points at
  most in 300 s of noisy closed loop at 1 kHz).

Entry points for other ``@njit`` code (a compiled closed loop): :func:`wire_reset`,
:func:`wire_step` (one step of a voltage command, or of a PWM duty with ``duty_input=True``)
and :func:`wire_event` (a load change, ambient step or wire break, at the caller's fault
times). Drivers: :func:`wire_run` (a drive sequence with faults) and
:func:`simulate_displacement` (parameter sets x recordings, in parallel); their Python side
is ``smaexp.plants.wire_sim``. The arrays' layout, the scalar helpers and the cold path live
in ``_wire_parts.py`` (re-exported here); numba's on-disk cache of a function is not invalidated
when a callee in another file changes, so importing this module flushes its cache when either
file changed (:func:`_flush_stale_cache`), and ``smaexp.compiled.executor.check_cache`` counts both
for the compiled loop.

Speed. A numba function that calls another one with array arguments (unless LLVM inlines the
callee) increfs and decrefs those arrays on every call: tens of ns. So :func:`wire_step` calls
only scalar helpers and writes the memory update, the stack walk and the spring's Newton
iteration out in place; the functions that take arrays run at reset and at fault events.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from numba import njit, prange

from ._wire_parts import (  # noqa: F401  (the layout and the cold path, re-exported)
    P_AF0, P_AMB0, P_AREA, P_AS0, P_B0, P_B1, P_CA, P_CAP, P_CM, P_DR, P_EA, P_ELASTIC, P_EM,
    P_HA0, P_HA1, P_KSH, P_LAT, P_LEN, P_LOAD0, P_MAXD, P_MF0, P_MINOR, P_MS0, P_PRE, P_PWM,
    P_RATE, P_RM, P_SPRING, P_STRAIN, P_T0, P_VHI, P_VLO, P_VS, P_VS2, S_AF, S_AH, S_AM, S_AMB,
    S_AS, S_BP, S_BROKEN, S_CMIN, S_CUR, S_D0, S_D1, S_DIR, S_DISP, S_DUTY, S_K, S_MASS, S_MF,
    S_MINOR, S_MS, S_N, S_SHIFT, S_STOP, S_T, S_TA, S_TB, S_TP, S_U, S_XI, S_XP, S_XS, S_ZHI, S_ZS,
    S_ZLO, S_SH, NPAR, NSTATE, NOUT, EV_LOAD, EV_AMBIENT, EV_BREAK, O_DISP, O_T, O_CUR, O_XI, O_DUTY,
    wire_event, wire_reset, _EPS_T, _JIT, _PI, _STEP, _br, _br_slope, _chord, _dy_spring, _mfrac,
    _mfrac_sh, _mslope, _mslope_sh, _y_spring)


# ---------------------------------------------------------------------------------------------
# the step (hot path: no calls with array arguments)
# ---------------------------------------------------------------------------------------------

@njit(**_STEP)
def wire_step(par, st, mem, command, dt, duty_input=False):
    """SimulatedWire.step's truth over ``dt`` s: ``command`` a voltage (V), or with
    ``duty_input`` a PWM wire's duty itself (clipped to [0, max_duty], NaN = 0). No time and
    no faults here: the caller applies :func:`wire_event` at the fault times, before the step
    (as the Python plant does)."""
    # -- drive (SimulatedWire.step, actuators.py)
    pwm = par[P_PWM] != 0.0
    v = 0.0
    duty = 0.0
    if duty_input:
        duty = command
        if not duty > 0.0:
            duty = 0.0
        elif duty > par[P_MAXD]:
            duty = par[P_MAXD]
        st[S_DUTY] = duty            # the switch's duty (SimulatedWire.drive)
        if st[S_BROKEN] != 0.0:
            duty = 0.0
    else:
        v = command
        if not v >= par[P_VLO]:
            v = par[P_VLO]
        elif v > par[P_VHI]:
            v = par[P_VHI]
        if pwm:
            duty = v / par[P_VS]
            duty = duty * duty
            if duty > par[P_MAXD]:
                duty = par[P_MAXD]
        st[S_DUTY] = duty
        if st[S_BROKEN] != 0.0:
            v = 0.0
            duty = 0.0
    # -- heat balance, eqs (30)-(33), latent heat as apparent capacity (thermal.py)
    temp = st[S_T]
    xi = st[S_XI]
    amb = st[S_AMB]
    r = par[P_RM] + par[P_DR] * (1.0 - xi)
    dta = temp - amb
    ha = par[P_HA0] + par[P_HA1] * abs(dta)
    if pwm:
        p = duty * par[P_VS2] / r
    else:
        p = v * v / r
    spring = par[P_SPRING] != 0.0
    shift = st[S_SHIFT]
    a_s, a_f, a_h, m_s, m_f, a_m = st[S_AS], st[S_AF], st[S_AH], st[S_MS], st[S_MF], st[S_AM]
    k_sh, rate, b0, b1 = par[P_KSH], par[P_RATE], par[P_B0], par[P_B1]
    minor = st[S_MINOR] != 0.0
    cap = par[P_CAP]
    lat = par[P_LAT]
    if lat > 0.0:
        if spring:
            u = temp - shift - k_sh * _y_spring(st[S_D0], st[S_D1], rate, b0, b1, xi)
        else:
            u = temp - shift
        if st[S_ZLO] < u < st[S_ZHI]:
            # MartensiteHysteresis.slope in the direction of the net heat flow
            heating = p > ha * dta
            um = st[S_U]
            if heating == (st[S_DIR] > 0):
                cmin, k, ta, tb, zs, sh, c_xs, c_xp = (st[S_CMIN], st[S_K], st[S_TA], st[S_TB],
                                                       st[S_ZS], st[S_SH], st[S_XS], st[S_XP])
            else:
                n = int(st[S_N])
                c_xs, c_xp = st[S_XI], mem[n - 1, 1]
                cmin, k, _, ta, tb, zs = _chord(heating, um, c_xs, mem[n - 1, 0], c_xp,
                                                mem[n - 2, 1], minor, a_s, a_f, a_h, m_s, m_f, a_m)
                sh = math.sin(0.5 * _PI * zs)
            if cmin != 0.0:
                s = abs(_mslope_sh(um, ta, tb, zs, sh, c_xs, c_xp))
            else:
                s = abs(k * _br_slope(heating, um, a_s, a_f, a_h, m_s, m_f, a_m))
            if spring:   # SpringLoad.path_slope
                s = s / (1.0 - k_sh * _dy_spring(st[S_D0], st[S_D1], rate, b0, b1, xi) * s)
            cap += lat * s
    t_inf = amb + p / ha
    temp = t_inf + (temp - t_inf) * math.exp(-ha / cap * dt)
    st[S_T] = temp
    # -- the effective temperature the memory moves to
    if spring:
        # SpringLoad.solve: u with u = target - K y(xi(u)), safeguarded Newton
        target = temp - shift
        d0, d1 = st[S_D0], st[S_D1]
        u0 = st[S_U]
        up = st[S_DIR] > 0
        us = target - k_sh * _y_spring(d0, d1, rate, b0, b1, st[S_XI])
        if us != u0:
            if us > u0:
                lo = u0
                hi = us
            else:
                lo = us
                hi = u0
            for _ in range(60):
                # MartensiteHysteresis.probe_effective(us): (pxi, ps)
                if us == u0:
                    pxi = st[S_XI]
                    ps = 0.0
                else:
                    heating = us > u0
                    if heating == up and ((us < st[S_TP]) if heating else (us > st[S_TP])):
                        pc, pk, pbp, pta, ptb, pzs = (st[S_CMIN], st[S_K], st[S_BP], st[S_TA],
                                                      st[S_TB], st[S_ZS])
                        pxs, pxp = st[S_XS], st[S_XP]
                    else:   # across a reversal here or a passed target: walk the stack
                        n = int(st[S_N])
                        if heating != up:
                            top_t = u0
                            top_x = st[S_XI]
                            i = n - 1
                        else:
                            top_t = mem[n - 1, 0]
                            top_x = mem[n - 1, 1]
                            i = n - 2
                        if heating:
                            while us >= mem[i, 0]:
                                i -= 2
                                top_t = mem[i + 1, 0]
                                top_x = mem[i + 1, 1]
                        else:
                            while us <= mem[i, 0]:
                                i -= 2
                                top_t = mem[i + 1, 0]
                                top_x = mem[i + 1, 1]
                        pxs, pxp = top_x, mem[i, 1]
                        pc, pk, pbp, pta, ptb, pzs = _chord(heating, top_t, top_x, mem[i, 0], pxp,
                                                            mem[i - 1, 1] if i > 0 else 0.0, minor,
                                                       a_s, a_f, a_h, m_s, m_f, a_m)
                    if pc != 0.0:
                        pxi = _mfrac(heating, us, pta, ptb, pzs, pxs, pxp)
                    else:
                        pxi = pxp + pk * (_br(heating, us, a_s, a_f, a_h, m_s, m_f, a_m) - pbp)
                    if pxi < 0.0:
                        pxi = 0.0
                        ps = 0.0
                    elif pxi > 1.0:
                        pxi = 1.0
                        ps = 0.0
                    elif pc != 0.0:
                        ps = _mslope(us, pta, ptb, pzs, pxs, pxp)
                    else:
                        ps = pk * _br_slope(heating, us, a_s, a_f, a_h, m_s, m_f, a_m)
                f = us - target + k_sh * _y_spring(d0, d1, rate, b0, b1, pxi)
                if f == 0.0:
                    break
                if f > 0.0:
                    hi = us
                else:
                    lo = us
                step = f / (1.0 + k_sh * _dy_spring(d0, d1, rate, b0, b1, pxi) * ps)
                if abs(step) <= 1e-13 * (1.0 + abs(us)):
                    break
                un = us - step
                if not (lo < un < hi):
                    un = 0.5 * (lo + hi)
                us = un
        else:
            us = u0
        u = us + shift - shift   # as update(us + shift) does
    else:
        u = temp - shift
    # -- MartensiteHysteresis.update
    du = u - st[S_U]
    if du != 0.0:
        if (du > 0.0) != (st[S_DIR] > 0):   # a reversal: push the present point
            n = int(st[S_N])
            if n >= mem.shape[0]:
                raise IndexError("wire kernel: hysteresis memory full (raise its capacity)")
            mem[n, 0] = st[S_U]
            mem[n, 1] = st[S_XI]
            n += 1
            st[S_N] = n
            tp = mem[n - 2, 0]
            c_up = tp > mem[n - 1, 0]
            st[S_DIR] = 1.0 if c_up else -1.0
            st[S_CMIN], st[S_K], st[S_BP], st[S_TA], st[S_TB], st[S_ZS] = _chord(
                c_up, mem[n - 1, 0], mem[n - 1, 1], tp, mem[n - 2, 1],
                mem[n - 3, 1] if n > 2 else 0.0, minor, a_s, a_f, a_h, m_s, m_f, a_m)
            st[S_SH] = math.sin(0.5 * _PI * st[S_ZS])
            st[S_XS] = mem[n - 1, 1]
            st[S_XP] = mem[n - 2, 1]
            st[S_TP] = tp
        heating = st[S_DIR] > 0
        if (u >= st[S_TP]) if heating else (u <= st[S_TP]):   # wiping-out
            n = int(st[S_N])
            if heating:
                while u >= mem[n - 2, 0]:
                    n -= 2
            else:
                while u <= mem[n - 2, 0]:
                    n -= 2
            st[S_N] = n
            tp = mem[n - 2, 0]
            c_up = tp > mem[n - 1, 0]
            st[S_DIR] = 1.0 if c_up else -1.0
            st[S_CMIN], st[S_K], st[S_BP], st[S_TA], st[S_TB], st[S_ZS] = _chord(
                c_up, mem[n - 1, 0], mem[n - 1, 1], tp, mem[n - 2, 1],
                mem[n - 3, 1] if n > 2 else 0.0, minor, a_s, a_f, a_h, m_s, m_f, a_m)
            st[S_SH] = math.sin(0.5 * _PI * st[S_ZS])
            st[S_XS] = mem[n - 1, 1]
            st[S_XP] = mem[n - 2, 1]
            st[S_TP] = tp
        if st[S_CMIN] != 0.0:
            xi = _mfrac_sh(heating, u, st[S_TA], st[S_TB], st[S_ZS], st[S_SH], st[S_XS], st[S_XP])
        else:
            b = _br(heating, u, a_s, a_f, a_h, m_s, m_f, a_m)
            xi = st[S_XP] + st[S_K] * (b - st[S_BP])
        if xi < 0.0:
            xi = 0.0
        elif xi > 1.0:
            xi = 1.0
        st[S_U] = u
        st[S_XI] = xi
    # -- displacement, current
    if st[S_BROKEN] != 0.0:
        st[S_DISP] = st[S_STOP]
    elif spring:
        st[S_DISP] = _y_spring(st[S_D0], st[S_D1], rate, b0, b1, xi)
    else:
        st[S_DISP] = st[S_D0] + st[S_D1] * xi
    if pwm:
        st[S_CUR] = math.sqrt(duty) * par[P_VS] / r
    else:
        st[S_CUR] = v / r


# ---------------------------------------------------------------------------------------------
# drivers (here, not in wire_sim.py: numba's cache does not see changes in another file's callees)
# ---------------------------------------------------------------------------------------------

@njit(**_STEP)
def _outputs(st, out, k):
    out[k, O_DISP] = st[S_DISP]
    out[k, O_T] = st[S_T]
    out[k, O_CUR] = st[S_CUR]
    out[k, O_XI] = st[S_XI]
    out[k, O_DUTY] = st[S_DUTY]


@njit(**_JIT)
def wire_run(par, st, mem, cmd, dts, duty_input, ev_t, ev_kind, ev_val, out):
    """Reset, then ``len(cmd)`` steps; ``out[0]`` the reset state, ``out[k + 1]`` after step k.

    Events (sorted as ``smaexp.plants.faults.edges`` sorts them) act at the first step whose
    accumulated time reaches them within 1e-9 s, with the same two comparisons as the Python
    plant (``t >= at - eps`` opens the check, ``at <= t + eps`` applies).
    """
    wire_reset(par, st, mem)
    t = 0.0
    ne = ev_t.shape[0]
    i = 0
    if ne > 0 and 0.0 >= ev_t[0] - _EPS_T:
        while i < ne and ev_t[i] <= 0.0 + _EPS_T:
            wire_event(par, st, mem, ev_kind[i], ev_val[i])
            i += 1
    _outputs(st, out, 0)
    for k in range(cmd.shape[0]):
        dt = dts[k]
        t = t + dt
        if i < ne and t >= ev_t[i] - _EPS_T:
            while i < ne and ev_t[i] <= t + _EPS_T:
                wire_event(par, st, mem, ev_kind[i], ev_val[i])
                i += 1
        wire_step(par, st, mem, cmd[k], dt, duty_input)
        _outputs(st, out, k + 1)


@njit(parallel=True, **_JIT)
def simulate_displacement(pars, cmd, dts, starts, duty_input, capacity, out):
    """True displacement of ``len(pars)`` wires on each of several drive sequences.

    ``cmd``/``dts`` hold the recordings one after another, recording j from ``starts[j]`` to
    ``starts[j + 1]``; ``out[b]`` gets, for each recording, its reset displacement and one
    value per step (``starts[j] + j`` to ``starts[j + 1] + j``). The (parameter set,
    recording) pairs run in parallel on numba's threads.
    """
    nb = pars.shape[0]
    nr = starts.shape[0] - 1
    for task in prange(nb * nr):
        b = task // nr
        j = task % nr
        par = pars[b]
        st = np.zeros(NSTATE)
        mem = np.empty((capacity, 2))
        wire_reset(par, st, mem)
        o = starts[j] + j
        out[b, o] = st[S_DISP]
        for k in range(starts[j], starts[j + 1]):
            wire_step(par, st, mem, cmd[k], dts[k], duty_input)
            o += 1
            out[b, o] = st[S_DISP]


# -- numba's cache across files ----------------------------------------------------------------

def _flush_stale_cache() -> None:
    """Flush this module's on-disk numba cache when ``_wire_parts.py`` (its callees) changed:
    numba checks only a function's own file. A stamp named by the two files' hash sits in the
    cache folder (as ``smaexp.compiled.executor.check_cache`` does for the loop kernels)."""
    here = Path(__file__)
    try:
        fp = hashlib.sha256(here.read_bytes() + (here.parent / "_wire_parts.py").read_bytes()).hexdigest()[:16]
        funcs = [f for f in (wire_step, _outputs, wire_run, simulate_displacement)]
        folder = Path(funcs[0]._cache.cache_path)
        stamp = folder / f"smaexp-wire-{fp}.stamp"
        if stamp.exists():
            return
        for f in funcs:
            f._cache.flush()
        for old in folder.glob("smaexp-wire-*.stamp"):
            old.unlink()
        stamp.write_text("the numba cache of smaexp.plants._wire_kernel matches these sources\n")
    except (OSError, AttributeError):
        return


_flush_stale_cache()
