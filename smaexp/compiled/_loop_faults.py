"""The simulated wire's injected faults inside the compiled loop (numba).

Private to :mod:`smaexp.compiled._loop_block`; packed by :func:`pack_faults`. The fault edges of
:func:`smaexp.plants.faults.edges` act as in :meth:`smaexp.plants.sma.SimulatedWire.step`: the
plant's own clock (``t += dt``, accumulated as the Python plant accumulates it) reaches the next
edge within 1e-9 s before the step's physics, and every edge due is applied in order; a
reading goes through its channel's faults (:meth:`smaexp.plants.faults.ChannelFaults.apply`:
dropout NaN, then the open thermocouple's rail, then stuck) after the sensor has read it (the
normal is drawn either way). A noise burst's total sigma (``math.hypot`` of the sensor's own and
the bursts', in the order the Python list sums them) is computed here in Python when packing,
as the edge's value: the kernel only sets it.

Arrays (float64): ``ft`` = (plant clock, next edge index, next edge time - 1e-9); ``ev`` one row
per edge (time, action ``F_*``, channel 0 temperature / 1 displacement, value); ``cf`` one row
per channel (``X_*``: dropouts, stuck count, hold set, hold, rail set, rail).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..plants._wire_kernel import EV_AMBIENT, EV_BREAK, EV_LOAD, wire_event
from ..plants.faults import DEFAULT_OPEN_READING_C, DEFAULT_STOP_MM, ChannelFaults
from ._loop_kernel import N_REF, N_SIG

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: a function called once per step (or more) that allocates nothing: compiled without numba's
#: reference counting (``_nrt=False``; why: ``smaexp/compiled/_loop_kernel.py``, ``_STEP``)
_STEP = dict(_JIT, _nrt=False)
_EPS_T = 1e-9  # s, as smaexp.plants.sma

(F_DROP_ON, F_DROP_OFF, F_STUCK_ON, F_STUCK_OFF, F_SIGMA, F_RAIL, F_BREAK, F_AMBIENT,
 F_LOAD) = range(9)
X_DROP, X_STUCK, X_HASHOLD, X_HOLD, X_HASRAIL, X_RAIL = range(6)


@njit(**_STEP)
def apply_edges(ft, ev, cf, sen, par, st, mem, last_t, last_d):
    """SimulatedWire._apply_edges at the plant clock ``ft[0]``; ``last_t``/``last_d``: the last
    readings (a stuck channel holds its last reading before the edge)."""
    t = ft[0]
    i = int(ft[1])
    ne = ev.shape[0]
    while i < ne and ev[i, 0] <= t + _EPS_T:
        code = int(ev[i, 1])
        ch = int(ev[i, 2])
        val = ev[i, 3]
        if code == F_DROP_ON:
            cf[ch, X_DROP] += 1.0
        elif code == F_DROP_OFF:
            cf[ch, X_DROP] -= 1.0
        elif code == F_STUCK_ON:
            if cf[ch, X_STUCK] == 0.0:
                cf[ch, X_HASHOLD] = 1.0
                cf[ch, X_HOLD] = last_t if ch == 0 else last_d
            cf[ch, X_STUCK] += 1.0
        elif code == F_STUCK_OFF:
            cf[ch, X_STUCK] -= 1.0
            if cf[ch, X_STUCK] == 0.0:
                cf[ch, X_HASHOLD] = 0.0
        elif code == F_SIGMA:
            sen[ch, N_SIG] = val
        elif code == F_RAIL:
            cf[0, X_HASRAIL] = 1.0
            cf[0, X_RAIL] = val
        elif code == F_BREAK:
            wire_event(par, st, mem, EV_BREAK, val)
        elif code == F_AMBIENT:
            wire_event(par, st, mem, EV_AMBIENT, val)
            sen[0, N_REF] = val
        elif code == F_LOAD:
            wire_event(par, st, mem, EV_LOAD, val)
        i += 1
    ft[1] = i
    ft[2] = ev[i, 0] - _EPS_T if i < ne else math.inf


@njit(inline="always", **_STEP)
def fault_read(cf, ch, reading):
    """ChannelFaults.apply (a channel nothing acts on returns its reading)."""
    if cf[ch, X_DROP] != 0.0:
        return np.nan
    if cf[ch, X_HASRAIL] != 0.0:
        return cf[ch, X_RAIL]
    if cf[ch, X_STUCK] != 0.0:
        if cf[ch, X_HASHOLD] == 0.0:
            cf[ch, X_HASHOLD] = 1.0
            cf[ch, X_HOLD] = reading
        return cf[ch, X_HOLD]
    return reading


# -- Python side: the plant's faults into the arrays (after its reset) ----------------------------

_CODES = {("dropout", True): F_DROP_ON, ("dropout", False): F_DROP_OFF,
          ("stuck", True): F_STUCK_ON, ("stuck", False): F_STUCK_OFF}


def _channel_state(c: ChannelFaults) -> list[float]:
    return [float(c.dropouts), float(c.stuck), 0.0 if c.hold is None else 1.0,
            0.0 if c.hold is None else float(c.hold), 0.0 if c.rail is None else 1.0,
            0.0 if c.rail is None else float(c.rail)]


def pack_faults(plant):
    """``(ft, ev, cf, truth)`` of a reset :class:`~smaexp.plants.sma.SimulatedWire`: its fault
    clock and state as the reset left them, its edges as rows, and the truth events the reset
    applied at t = 0 (``(EV_*, value)``, for the compiled wire's own reset)."""
    rows = []
    bursts = {0: ChannelFaults(), 1: ChannelFaults()}
    noise = {0: plant._tc.params.noise, 1: plant._lv.params.noise}
    truth = []
    for i, (at, _, f, starting) in enumerate(plant._edges):
        ch = 0 if f.channel == "temperature" else 1
        code, val = _CODES.get((f.kind, starting)), 0.0
        if f.kind == "noise_burst":  # SimulatedWire._apply: the sensor's sigma after the edge
            b = bursts[ch]
            b.start_burst(f.sigma) if starting else b.end_burst(f.sigma)
            code, val = F_SIGMA, math.hypot(noise[ch], b.burst_sigma())
        elif f.kind == "open_thermocouple":
            code, val = F_RAIL, DEFAULT_OPEN_READING_C if f.reading_c is None else f.reading_c
        elif f.kind == "wire_break":
            code, val = F_BREAK, DEFAULT_STOP_MM if f.stop_mm is None else f.stop_mm
        elif f.kind == "ambient_step":
            code, val = F_AMBIENT, f.ambient_c
        elif f.kind == "load_change":
            code, val = F_LOAD, f.mass_g
        if code is None:
            raise ValueError(f"fault kind {f.kind!r} is not compiled")
        rows.append((at, code, ch, val))
        if i < plant._edge_i and code in (F_BREAK, F_AMBIENT, F_LOAD):
            truth.append(({F_BREAK: EV_BREAK, F_AMBIENT: EV_AMBIENT, F_LOAD: EV_LOAD}[code], val))
    ev = np.array(rows, dtype=np.float64).reshape(-1, 4)
    ft = np.array([plant._t, plant._edge_i, plant._next_edge], dtype=np.float64)
    cf = np.array([_channel_state(plant._tf), _channel_state(plant._df)], dtype=np.float64)
    return ft, ev, cf, truth
