"""The controllers' state into the compiled loop's arrays and back (:mod:`smaexp.compiled.executor`).

``pack_controller`` after the controller's own ``reset``; ``sync_back`` at every ``take``: the
PID's components and memory, an inverse controller's command clip, weight-record time, rate
filters and identification log, and the safety's counters go back to the Python objects, so
that everything read after (or between) blocks sees what the Python loop would have left.
"""

from __future__ import annotations

import numpy as np

from ..control.inverse import InverseKPController
from ..control.inverse_glomap import InverseGloMapController
from ..control.kp_pi import InverseKPPIController
from ..control.open_loop import OpenLoopDuty
from ..control.oracle import FastestCoolingBound, OracleInverseController
from ..control.pid import DisplacementPID, OpenLoopVoltage
from . import _loop_kernel as L
from . import _loop_kppi as H
from . import _loop_oracle as K

_E1 = np.zeros(1)
_E2 = np.zeros((1, 1))


class WeightBuffer:
    """The weight records of one compiled call (a row per record: the weights, then the step's
    model prediction), handed to the controller's recorder, and to an attached viewer's
    ``write_model`` as ``InverseBase._record`` hands them, after it."""

    def __init__(self, n_weights: int, every: float, dt: float):
        self.n_weights, self.every, self.dt = n_weights, every, dt
        self.t = np.zeros(0)
        self.rows = np.zeros((0, n_weights + 1))

    def ensure(self, m: int) -> None:
        cap = int(m * self.dt / self.every) + 2
        if self.t.size < cap:
            self.t = np.zeros(cap)
            self.rows = np.zeros((cap, self.n_weights + 1))

    def flush(self, ctrl, wn: np.ndarray) -> None:
        rec, viewer, nw, n = ctrl._weights, ctrl._viewer, self.n_weights, int(wn[0])
        rec.extend(self.t[:n], self.rows[:n, :nw])
        for i in range(n if viewer is not None else 0):
            t, row = float(self.t[i]), self.rows[i, :nw]
            if viewer is not None:
                pred = float(self.rows[i, nw])
                viewer.write_model(t, _matrix(ctrl, row), pred if pred == pred else None)
        wn[0] = 0


def _matrix(ctrl, row: np.ndarray) -> np.ndarray:
    """``weight_matrix()`` as it was when ``row`` was recorded: KP's upper triangle is the row
    (its lower triangle is never adapted), GLO-MAP's matrix is the row itself."""
    if isinstance(ctrl, InverseKPController):
        m = ctrl.model.theta_.copy()
        m[ctrl._iu] = row
        return m
    return row.copy()


def _pid_arrays(pid):
    pp = np.array([pid.kp, pid.ki, pid.kd, pid.derivative_tau, pid._lo, pid._hi], dtype=np.float64)
    ps = np.zeros(9)
    ps[L.R_P], ps[L.R_I], ps[L.R_D], ps[L.R_OUT] = pid.p, pid.i, pid.d, pid.output
    if pid._y_prev is not None:
        ps[L.R_YPREV], ps[L.R_HASPREV] = pid._y_prev, 1.0
    ps[L.R_GAP] = pid._gap
    if pid._bump_to is not None:
        ps[L.R_BUMP], ps[L.R_HASBUMP] = pid._bump_to, 1.0
    return pp, ps


def _net(m):
    return [m._lo, m._inv_h, float(m._ne), 1.0 if m._thesis else 0.0]


def _kppi_arrays(c):
    """KP + PI's parameters and state (:mod:`smaexp.compiled._loop_kppi`) and its position PID's."""
    hb, tp, g = c.heat_balance, c.temp_pid, c._gap
    hp = np.zeros(H.NH)
    hp[H.H_CASCADE] = 1.0 if c._cascade else 0.0
    hp[H.H_FFGAIN], hp[H.H_FADE] = c.ff_gain, c.ff_fade_mm
    hp[H.H_ANTIC], hp[H.H_SCALE] = (1.0 if c.anticipate else 0.0), g.scale
    hp[H.H_GRTAU], hp[H.H_GJUMP], hp[H.H_GQUIET] = g.rate_tau_s, g.jump_mm_s, g.quiet_s
    hp[H.H_GMOVED], hp[H.H_GLATCH] = g.moved_mm, g.latch_max_s
    hp[H.H_HBGAIN], hp[H.H_HBLEAD], hp[H.H_HBAMB] = c._hb_gain, c._hb_lead, c._hb_amb
    hp[H.H_RTAU], hp[H.H_VMIN], hp[H.H_VMAX] = c.rate_tau_s, c.v_min, c.v_max
    hp[H.H_TPVMIN], hp[H.H_TPVMAX], hp[H.H_GRID] = tp.v_min, tp.v_max, c._grid_step
    if hb is not None:
        hp[H.H_TAU], hp[H.H_R], hp[H.H_C] = hb.tau_s, hb.resistance_ohm, hb.heat_capacity_j_k
    hs = np.zeros(H.NJ)
    hs[H.J_TFFPREV], hs[H.J_DTFF] = c._tff_prev, c._dtff
    hs[H.J_RELEASED] = 1.0 if g.released else 0.0
    hs[H.J_RPREV], hs[H.J_RD], hs[H.J_RDD], hs[H.J_QUIET] = g._r_prev, g._rd, g._rdd, g._quiet_until
    hs[H.J_LATCH], hs[H.J_LATCHD], hs[H.J_LATCHEND] = g._latch, g._latch_d, g._latch_end
    return (hp, hs, *_pid_arrays(c.position_pid))


def _oracle_arrays(truth):
    """The oracle's WireTruth (:mod:`smaexp.compiled._loop_oracle`): the displacement map at the
    present load and the thermocouple's settled reading (constant on a wire without faults)."""
    op = np.zeros(max(K.NK, H.NH))
    op[K.K_D0], op[K.K_D1] = truth._coefficients()
    p = truth._tcp
    op[K.K_IDENT] = 1.0 if (p.coupling == 1.0 and p.gain_error == 0.0 and p.offset == 0.0) else 0.0
    op[K.K_COUPLING], op[K.K_GAIN], op[K.K_OFFSET] = p.coupling, p.gain_error, p.offset
    op[K.K_AMB] = truth.plant.ambient_c
    return op


def _pid_back(pid, pp, ps) -> None:
    pid.p, pid.i, pid.d, pid.output = (float(ps[L.R_P]), float(ps[L.R_I]), float(ps[L.R_D]),
                                       float(ps[L.R_OUT]))
    pid._y_prev = float(ps[L.R_YPREV]) if ps[L.R_HASPREV] else None
    pid._gap = float(ps[L.R_GAP])
    pid._bump_to = float(ps[L.R_BUMP]) if ps[L.R_HASBUMP] else None
    pid._lo, pid._hi = float(pp[L.Q_LO]), float(pp[L.Q_HI])  # KP + PI moves them every step


def _kppi_back(c, hp, hs, qp, qs) -> None:
    _pid_back(c.position_pid, qp, qs)
    c._tff_prev, c._dtff = float(hs[H.J_TFFPREV]), float(hs[H.J_DTFF])
    g = c._gap
    g.released = bool(hs[H.J_RELEASED])
    g._r_prev, g._rd, g._rdd = float(hs[H.J_RPREV]), float(hs[H.J_RD]), float(hs[H.J_RDD])
    g._quiet_until, g._latch = float(hs[H.J_QUIET]), int(hs[H.J_LATCH])
    g._latch_d, g._latch_end = float(hs[H.J_LATCHD]), float(hs[H.J_LATCHEND])


def pack_controller(ex, c) -> None:
    ex.cp = np.zeros(19)
    ex.cs = np.zeros(12)
    ex.kp_arrays = (_E2, _E2, _E2, _E1, 1.0, _E2, _E1, _E2, _E1, _E1, _E1, _E1)
    ex.glo_arrays = (np.zeros((3, 4)), _E2, _E2, _E2, _E1, _E1, _E1, np.zeros((0, 0)), _E1, _E1,
                     np.zeros(4))
    ex.lg = np.zeros((4, 2))
    ex.lgs = np.zeros(3)
    ex.wn = np.zeros(1, dtype=np.int64)
    ex._w = None
    ex._no_wt, ex._no_wrows = _E1, _E2
    ex.pp, ex.ps = np.zeros(6), np.zeros(9)
    ex.kppi_arrays = (np.zeros(H.NH), np.zeros(H.NJ), np.zeros(6), np.zeros(9))
    if isinstance(c, OpenLoopVoltage):
        ex.kind = L.C_OPEN_V
        ex.cp[L.A_VLO], ex.cp[L.A_VHI] = c._lo, c._hi
        ex.cs[L.B_V] = c._v
        return
    if isinstance(c, OracleInverseController):
        ex.kind = L.C_ORACLE
        ex.pp, ex.ps = _pid_arrays(c.temp_pid.pid)
        ex.cp[L.A_TLO], ex.cp[L.A_THI] = c._lo, c._hi
        ex.cs[L.B_TCL] = c._tc
        ex.kppi_arrays = (_oracle_arrays(c.truth), *ex.kppi_arrays[1:])
        return
    if isinstance(c, FastestCoolingBound):
        ex.kind = L.C_BOUND
        ex.cp[L.A_VHI] = c.v_max
        return
    if isinstance(c, OpenLoopDuty):
        ex.kind = L.C_OPEN_DUTY
        ex.cp[L.A_VHI], ex.cp[L.A_VS] = c._hi, c._vs
        ex.cs[L.B_V] = c._v
        return
    if not isinstance(c, (InverseKPController, InverseGloMapController)):
        ex.kind = L.C_PID_D if isinstance(c, DisplacementPID) else L.C_PID_T
        ex.pp, ex.ps = _pid_arrays(c.pid)
        return
    ex.pp, ex.ps = _pid_arrays(c.temp_pid.pid)
    cp, cs = ex.cp, ex.cs
    cp[L.A_ADAPT] = 1.0 if c.adapt else 0.0
    cp[L.A_GLO], cp[L.A_GHI] = c._alo, c._ahi
    cp[L.A_TRACK] = 1.0 if c.mode == "track" else 0.0
    cp[L.A_TLO], cp[L.A_THI], cp[L.A_EVERY] = c._t_lo, c._t_hi, c._every
    cs[L.B_TCL], cs[L.B_NEXTW], cs[L.B_TLAST] = c._tc_last, c._next_w, c._t_last
    log = c._log
    ex.lg = np.array([log._s, log._n, log._sw, log._nw], dtype=np.float64)
    ex.lgs = np.array([log._w, log._inv_w, log.t_last], dtype=np.float64)
    ex._w = WeightBuffer(len(c.weight_names()), c._every, ex.dt)
    if isinstance(c, InverseKPController):
        ex.kind = L.C_KP
        cp[L.A_DTG] = float(ex.dt) * float(c._gamma)   # as KPMemory.adapt_step
        cp[L.A_WIRE] = 1.0 if c._wire else 0.0
        K = int(c.model.K)
        ex.kp_arrays = (c.model.theta_, c._lo, c._hi, c.model.grid_, float(c._id._inv_a),
                        c._id._kappa, c._id._state, c._cmd._kappa, c._cmd._state, np.empty(K),
                        np.empty(K * K + L.PAIRWISE_SCRATCH), np.zeros(2 * K + 2))  # (the last: _loop_kp's kc)
        if isinstance(c, InverseKPPIController):
            ex.kind = L.C_KPPI
            ex.kppi_arrays = _kppi_arrays(c)
        return
    ex.kind = L.C_GLO
    rm, cm = c.rate_model, c.cooling_model
    cp[L.A_GAIN], cp[L.A_RGAIN], cp[L.A_LEAD], cp[L.A_TAU] = c._gain, c._rgain, c._lead, c._tau
    cp[L.A_HIB] = c._half_inv_band
    cp[L.A_RATE] = 1.0 if rm is not None else 0.0
    cp[L.A_COOL] = 1.0 if cm is not None else 0.0
    nets = [c.model, rm if rm is not None else c.model, cm if cm is not None else c.model]
    if c._prev is not None:
        cs[L.B_HASPREV] = 1.0
        cs[L.B_PD], cs[L.B_PT], cs[L.B_PR] = c._prev
    cs[L.B_DD], cs[L.B_DT], cs[L.B_DR], cs[L.B_WB] = c._dd, c._dT, c._dr, c._w_branch
    size = max(2 * m.basis_.shape[0] for m in nets)
    coefs = [c.model.coef_, rm.coef_ if rm is not None else _E1, cm.coef_ if cm is not None else _E1]
    ex.glo_arrays = (np.array([_net(m) for m in nets], dtype=np.float64),
                     *(np.ascontiguousarray(m.basis_, dtype=np.float64) for m in nets),
                     *coefs, np.zeros((0, 0)), np.empty(size),
                     np.empty(max(x.size for x in coefs)), np.zeros(4))


def sync_back(ex) -> None:
    """The arrays' state back into the Python controller and safety objects."""
    c = ex.controller
    pid = None
    inverse = isinstance(c, (InverseKPController, InverseGloMapController))
    if inverse or ex.kind == L.C_ORACLE:
        pid = c.temp_pid.pid
    elif ex.kind in (L.C_PID_D, L.C_PID_T):
        pid = c.pid
    if pid is not None:
        _pid_back(pid, ex.pp, ex.ps)
    if ex.kind == L.C_KPPI:
        _kppi_back(c, *ex.kppi_arrays)
    elif ex.kind == L.C_ORACLE:
        c._tc = float(ex.cs[L.B_TCL])
    cs = ex.cs
    if ex.kind in (L.C_OPEN_V, L.C_OPEN_DUTY):
        c._v = float(cs[L.B_V])
    if inverse:
        c._tc_last, c._next_w, c._t_last = (float(cs[L.B_TCL]), float(cs[L.B_NEXTW]),
                                            float(cs[L.B_TLAST]))
        log = c._log
        log._s, log._sw = ex.lg[0].tolist(), ex.lg[2].tolist()
        log._n, log._nw = ex.lg[1].astype(np.int64).tolist(), ex.lg[3].astype(np.int64).tolist()
        log._w, log._inv_w, log.t_last = (float(x) for x in ex.lgs)
        if ex.kind in (L.C_KP, L.C_KPPI) and c._wire and cs[L.B_HASPREV] and c.mode == "track":
            # the command memory of the last step: the wire's memory advanced to the reference
            c._cmd.copy_from(c._id)
            c._cmd.step(float(cs[L.B_V]))
            cs[L.B_HASPREV] = 0.0
        if ex.kind == L.C_GLO:
            if cs[L.B_HASPREV]:
                c._prev = (float(cs[L.B_PD]), float(cs[L.B_PT]), float(cs[L.B_PR]))
            c._dd, c._dT, c._dr, c._w_branch = (float(cs[L.B_DD]), float(cs[L.B_DT]),
                                                float(cs[L.B_DR]), float(cs[L.B_WB]))
    s, ss = ex.safety, ex.ss
    s.clamped = int(ss[L.G_CLAMPED])
    if ss[L.G_HASPREV]:
        s._prev = {"temperature": float(ss[L.G_PT]), "displacement": float(ss[L.G_PD])}
        s._since = {"temperature": float(ss[L.G_ST]), "displacement": float(ss[L.G_SD])}
        s._vrange = {"temperature": [float(ss[L.G_VT0]), float(ss[L.G_VT1])],
                     "displacement": [float(ss[L.G_VD0]), float(ss[L.G_VD1])]}
