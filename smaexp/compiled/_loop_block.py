"""The compiled closed loop's controller steps and its block of steps (numba).

Private to :mod:`smaexp.compiled.executor`; the components it calls and the array layouts are in
:mod:`smaexp.compiled._loop_kernel`. Each controller step repeats its Python controller's
operations in order: :class:`~smaexp.control.pid.DisplacementPID` /
:class:`~smaexp.control.pid.TemperaturePID` (``step``), ``OpenLoopVoltage``,
``OpenLoopDuty``, :class:`~smaexp.control.inverse.InverseKPController` (``_model_step``,
:mod:`smaexp.compiled._loop_kp`, and ``InverseBase._finish``),
:class:`~smaexp.control.inverse_glomap.InverseGloMapController` and KP + PI
(:class:`~smaexp.control.kp_pi.InverseKPPIController`, :mod:`smaexp.compiled._loop_kppi`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..models._kernels import _project
from ..plants._wire_kernel import (P_MAXD, P_PWM, P_VHI, P_VLO, P_VS, S_BROKEN, S_CUR, S_DISP, S_N,
                                   S_T, S_XI, wire_step)
from ._loop_kernel import (A_ADAPT, A_COOL, A_GAIN, A_GHI, A_GLO, A_HIB, A_LEAD, A_RATE, A_RGAIN,
                           A_TAU, A_THI, A_TLO, A_TRACK, A_VHI, A_VLO, A_VS, B_DD, B_DR, B_DT,
                           B_HASPREV, B_NEXTW, B_PD, B_PR, B_PT, B_TCL, B_TLAST, B_V, B_WB, C_BOUND,
                           C_KP, C_KPPI, C_OPEN_DUTY, C_ORACLE, C_OPEN_V, C_PID_D, C_PID_T, E_FULL,
                           E_INTERRUPT, E_NONE, E_TRIP, G_TRIP, O_ABOVE, O_CUR, O_D, O_DD, O_DT,
                           O_DUTY, O_ERR, O_I, O_P, O_CREC, O_PRED, O_RERR, O_RREC, O_T, O_TC, O_TT, O_V, O_VREC, O_XI, R_D,
                           R_I, R_P, _BRANCH_RATE, glo_fit1, glo_predict1, log_add, pid_update,
                           safety_check, sensor_read)
from ._loop_kp import _kp_model, _record, kc_reset
from ._loop_faults import apply_edges, fault_read
from ._loop_kppi import kppi_step
from ._loop_oracle import oracle_command

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT, _nrt=False)  # (as run_steps: allocates nothing)
def _glo_model(cp, cs, t, reference, d, T, dt, netp, P0, P1, P2, c0, c1, c2, G, vals, upd, lg,
               lgs, res):
    """InverseGloMapController.step up to ``_finish``: res = (T_cmd, prediction, error,
    rate error)."""
    rate = cp[A_RATE] != 0.0
    cool = cp[A_COOL] != 0.0
    if rate or cool:  # _rates
        if cs[B_HASPREV] != 0.0:
            alpha = dt / (cp[A_TAU] + dt)
            for idx in range(3):
                new = d if idx == 0 else (T if idx == 1 else reference)
                old = cs[B_PD + idx]
                if new - new == 0.0 and old - old == 0.0:
                    raw = (new - old) / dt
                    cs[B_DD + idx] += alpha * (raw - cs[B_DD + idx])
        cs[B_HASPREV] = 1.0
        cs[B_PD] = d
        cs[B_PT] = T
        cs[B_PR] = reference
    inside = cp[A_GLO] <= d <= cp[A_GHI]
    use_cool = False
    moving = True
    if cool:
        use_cool = cs[B_DD] < 0.0
        moving = cs[B_DD] > _BRANCH_RATE or cs[B_DD] < -_BRANCH_RATE
    j = 2 if use_cool else 0
    Pn = P2 if use_cool else P0
    Cn = c2 if use_cool else c0
    if cp[A_ADAPT] != 0.0 and inside and moving:
        e = glo_fit1(d, T, netp, j, Pn, Cn, dt, cp[A_GAIN], G, vals, upd)
        pred = T - e if e == e else glo_predict1(d, netp, j, Pn, Cn, vals)
    else:
        pred = glo_predict1(d, netp, j, Pn, Cn, vals)
        e = T - pred
    log_add(lg, lgs, t, e, inside)
    er = np.nan
    if rate:
        finite = (d - d == 0.0) and (T - T == 0.0)
        if cp[A_ADAPT] != 0.0 and finite and inside:
            er = glo_fit1(cs[B_DD], cs[B_DT], netp, 1, P1, c1, dt, cp[A_RGAIN], G, vals, upd)
        elif finite:
            er = cs[B_DT] - glo_predict1(cs[B_DD], netp, 1, P1, c1, vals)
    if cp[A_TRACK] != 0.0:
        tc = glo_predict1(reference, netp, 0, P0, c0, vals)
        if cool:
            w = 0.5 + (reference - d) * cp[A_HIB]
            if w != w:
                w = cs[B_WB]
            w = 0.0 if w < 0.0 else (1.0 if w > 1.0 else w)
            cs[B_WB] = w
            tc = w * tc + (1.0 - w) * glo_predict1(reference, netp, 2, P2, c2, vals)
        if cp[A_LEAD] != 0.0:
            tc += cp[A_LEAD] * glo_predict1(cs[B_DR], netp, 1, P1, c1, vals)
    else:
        tc = reference
    res[0] = tc
    res[1] = pred
    res[2] = e
    res[3] = er


#: without numba's reference counting, as the step kernels (smaexp/compiled/_loop_kernel.py,
#: _STEP; the block allocates nothing either): with it, every array a function inlined here
#: (inline="always": the safety checks, the KP model's step, a fault's reading) takes got an
#: atomic increment and decrement per call. Over the thesis rig's recorded inputs, the adaptive
#: KP's model step inlined into a loop: 232 ns a step with reference counting, 142 without
#: (one process, min of 7); the block calls in bench_step_cost, old and new tree interleaved,
#: 3 pairs each: the PI sine 149-153 -> 136-143 ns a step, the adaptive KP 382-401 -> 301-315,
#: KP + PI 560-603 -> 480-514, GLO-MAP 524-569 -> 417-445
@njit(**_JIT, _nrt=False)
def run_steps(k, m, dt, ref, i0, stop, par, st, mem, sen, sy, zt, zd, zi, mv,
              kind, pp, ps, sf, ss, trip, cp, cs,
              theta, blo, bhi, grid, inv_a, kid, sid, kcmd, scmd, rv, flat, kc,
              netp, P0, P1, P2, c0, c1, c2, G, vals, upd, res, hp, hs, qp, qs, ft, ev, cf,
              rrows, lg, lgs, wt, wrows, wn, out, o0):
    """Up to ``m`` steps from step ``k`` with the references ``ref[i0:i0 + m]``; rows into
    ``out[:, o0:]``. Returns (steps taken, end: E_NONE, E_INTERRUPT, E_TRIP or E_FULL: the
    wire's memory of reversal points is full, the step's row is kept and the wire not advanced). ``stop``: the
    stop flag was set before this call (the first step commands 0 V and ends the run). ``kc``:
    the KP model's row sums while its weights are fixed (:mod:`smaexp.compiled._loop_kp`),
    checked again at each block's first step."""
    end = E_NONE
    n = 0
    projected = False
    faults = ev.shape[0] > 0  # the plant's fault edges (smaexp.compiled._loop_faults)
    replay = rrows.shape[0] > 0  # a replay: the measurements after each step, recorded
    kc_reset(kc)  # the memory may have been set from outside since the last block
    for j in range(m):
        t = k * dt
        r = ref[i0 + j]
        d = mv[0]
        T = mv[1]
        # -- the controller
        v = 0.0
        if kind == C_PID_D:
            v = pid_update(pp, ps, r, d, dt)
        elif kind == C_PID_T:
            v = pid_update(pp, ps, r, T, dt)
        elif kind == C_OPEN_V:
            x = r
            if x - x == 0.0:
                x = cp[A_VLO] if x < cp[A_VLO] else (cp[A_VHI] if x > cp[A_VHI] else x)
                cs[B_V] = x
            v = cs[B_V]
        elif kind == C_OPEN_DUTY:
            x = r
            if x - x == 0.0:
                x = 0.0 if x < 0.0 else (cp[A_VHI] if x > cp[A_VHI] else x)
                cs[B_V] = cp[A_VS] * math.sqrt(x)
            v = cs[B_V]
        elif kind == C_BOUND:  # FastestCoolingBound: full drive while the true wire is below
            if not (mv[2] < r):
                out[O_ABOVE, o0 + j] = 1.0
            else:
                v = cp[A_VHI]
                out[O_ABOVE, o0 + j] = 0.0
        elif kind == C_ORACLE:  # OracleInverseController.step (hp: the truth's map, _loop_oracle)
            if st[S_BROKEN] != 0.0:
                tc = cp[A_TLO]
            elif r - r == 0.0:
                tc = oracle_command(hp, st, mem, r)
            else:
                tc = cs[B_TCL]
            tc = cp[A_TLO] if tc < cp[A_TLO] else (cp[A_THI] if tc > cp[A_THI] else tc)
            cs[B_TCL] = tc
            v = pid_update(pp, ps, tc, T, dt)
            out[O_TC, o0 + j] = tc
        elif kind == C_KPPI:
            if not projected and cp[A_ADAPT] != 0.0 and cp[A_GLO] <= d <= cp[A_GHI]:
                _project(theta, blo, bhi)
                projected = True
            tff, pred, e = _kp_model(cp, t, r, d, T, dt, theta, blo, bhi, grid, inv_a, kid,
                                     sid, kcmd, scmd, rv, flat, kc, lg, lgs)
            out[O_PRED, o0 + j] = pred
            out[O_ERR, o0 + j] = e
            v = kppi_step(cp, cs, hp, hs, qp, qs, pp, ps, t, r, d, T, dt, tff, theta, grid,
                          inv_a, kid, sid, kcmd, scmd, rv, kc, wt, wrows, wn, out, o0 + j)
        else:
            if kind == C_KP:
                if not projected and cp[A_ADAPT] != 0.0 and cp[A_GLO] <= d <= cp[A_GHI]:
                    _project(theta, blo, bhi)
                    projected = True
                tc, pred, e = _kp_model(cp, t, r, d, T, dt, theta, blo, bhi, grid, inv_a, kid,
                                        sid, kcmd, scmd, rv, flat, kc, lg, lgs)
                cs[B_V] = r  # the last reference (the command memory's last input)
                cs[B_HASPREV] = 1.0
                er = np.nan
            else:
                _glo_model(cp, cs, t, r, d, T, dt, netp, P0, P1, P2, c0, c1, c2, G, vals, upd,
                           lg, lgs, res)
                tc = res[0]
                pred = res[1]
                e = res[2]
                er = res[3]
            # InverseBase._finish
            if tc - tc != 0.0:
                tc = cs[B_TCL]
            else:
                if tc < cp[A_TLO]:
                    tc = cp[A_TLO]
                elif tc > cp[A_THI]:
                    tc = cp[A_THI]
                cs[B_TCL] = tc
            v = pid_update(pp, ps, tc, T, dt)
            cs[B_TLAST] = t
            if t >= cs[B_NEXTW] - 1e-9:
                _record(cs, cp, t, pred, theta, c0, c1, c2, kind, wt, wrows, wn)
            out[O_TC, o0 + j] = tc
            out[O_PRED, o0 + j] = pred
            out[O_ERR, o0 + j] = e
            out[O_RERR, o0 + j] = er
        if kind != C_OPEN_V and kind != C_OPEN_DUTY and kind != C_BOUND:
            out[O_P, o0 + j] = ps[R_P]
            out[O_I, o0 + j] = ps[R_I]
            out[O_DD, o0 + j] = ps[R_D]
        # -- safety, the stop flag
        v = safety_check(sf, ss, trip, t, T, d, mv[4], v)
        if trip[0] != 0.0:
            ss[G_TRIP] = 1.0
        if stop and j == 0:
            v = 0.0
            end = E_INTERRUPT
        # -- the row: the measurement this step started from, the command
        o = o0 + j
        out[O_D, o] = mv[0]
        out[O_T, o] = mv[1]
        out[O_DT, o] = mv[2]
        out[O_TT, o] = mv[3]
        out[O_CUR, o] = mv[4]
        out[O_XI, o] = mv[5]
        out[O_VREC, o] = mv[6]
        out[O_CREC, o] = mv[7]
        out[O_RREC, o] = mv[8]
        out[O_V, o] = v
        if par[P_PWM] != 0.0:  # SimulatedWire.drive
            x = v
            if not x >= par[P_VLO]:
                x = par[P_VLO]
            elif x > par[P_VHI]:
                x = par[P_VHI]
            duty = x / par[P_VS]
            duty = duty * duty
            out[O_DUTY, o] = par[P_MAXD] if duty > par[P_MAXD] else duty
        k += 1
        n += 1
        if end != E_NONE:
            break
        if ss[G_TRIP] != 0.0:
            end = E_TRIP
            break
        if replay:  # ReplayPlant.step: the command is ignored
            mv[0] = rrows[j, 0]
            mv[1] = rrows[j, 1]
            mv[6] = rrows[j, 2]
            mv[7] = rrows[j, 3]
            mv[8] = rrows[j, 4]
            continue
        # -- the plant (a memory that cannot take one more reversal point ends the block here,
        # before wire_step would raise and lose the block's rows)
        if st[S_N] >= mem.shape[0]:
            end = E_FULL
            break
        if faults:  # SimulatedWire.step: its clock, the edges due, before the physics
            tpl = ft[0] + dt
            ft[0] = tpl
            if tpl >= ft[2]:
                apply_edges(ft, ev, cf, sen, par, st, mem, mv[1], mv[0])
        wire_step(par, st, mem, v, dt, False)
        temp = st[S_T]
        disp = st[S_DISP]
        yt = sensor_read(sen, sy, 0, temp, dt, zt, zi)
        if faults:
            yt = fault_read(cf, 0, yt)
        yd = sensor_read(sen, sy, 1, disp, dt, zd, zi)
        if faults:
            yd = fault_read(cf, 1, yd)
        mv[0] = yd
        mv[1] = yt
        mv[2] = disp
        mv[3] = temp
        mv[4] = st[S_CUR]
        mv[5] = st[S_XI]
    return n, end
