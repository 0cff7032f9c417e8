"""The compiled executor: blocks of steps of a simulated run in numba, bit for bit the Python loop.

:class:`CompiledSteps` offers the interface of :class:`smaexp.loop.steps.PythonSteps` (``start``,
``run``, ``take``, ``fault_row``, ``drive_zero``; see :mod:`smaexp.loop.steps`) and takes each
call's steps in one compiled function (:mod:`smaexp.compiled._loop_block`), never returning to Python
per step. Same seed, same rows: every recorded channel has the same float64 values (NaN at the
same places) as the Python executor's, the same trip at the same row with the same reason, the
same weight records and the same final models and identification log (the tests in
``tests/test_compiled.py`` compare every column with ``np.array_equal``).

What it covers, and why anything else takes the Python loop (the live serial rig, the replay
plant, faults, the oracle, a viewer receiving weights, ...): :mod:`smaexp.compiled.coverage`,
the one place that decides it (:func:`unsupported`); the trip records are made by the ``Safety``
object itself from the kernel's values.

Speed (``benchmarks/bench_scale.py``): a PI step costs about 0.5 us (the wire's truth and the
safety checks are most of it), an adaptive inverse KP step with K = 19 about 2-3 us (the
model's advance, the law's update and the command's probe of the advance), a KP + PI step
with K = 19 (the thesis-rig sine) about 1.7 us of CPU (against some 25 us on the Python loop,
measured under load). The kernel runs
without the GIL, so the session hands the rows to the data sink in a worker thread
(:class:`smaexp.loop.realtime.OffloadedSink`): the Parquet files are encoded on the second core
while the next block's steps are taken, and the close has no merge to do (the dataset is
streamed into ``signals.parquet`` as the run goes, :mod:`smaexp.store.dataset`).

How it is chosen: :func:`choose` takes the compiled executor when every component is covered
and the run is long enough to gain from it (``auto``, the default; :data:`MIN_STEPS`); ``outputs.executor: python`` in a spec, or the environment variable
``SMAEXP_EXECUTOR=python``, keeps the Python one (``compiled`` insists, and fails the run's
start with the reason if it cannot). The run's meta.json says which ran (``executor``) and,
for Python, why (``executor_reason``).

State: ``start`` resets the Python plant and controller (their own ``reset``) and copies their
state into arrays; the models' weights and memories are the controller's own arrays (updated
in place), everything else is copied back at every ``take``. The Python plant object itself is
not advanced (its sensors' Generators are: the normals are drawn from them ahead of use, in the
order the Python sensors draw them, BLOCK at a time).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from ..control.inverse import InverseKPController
from ..control.inverse_glomap import InverseGloMapController
from ..control.pid import DisplacementPID, TemperaturePID
from ..plants import _wire_kernel as W
from ..plants.sensors import BLOCK
from ..safety import Safety
from . import _loop_block, _loop_faults, _loop_kernel, _loop_kp, _loop_kppi, _loop_oracle
from . import _loop_kernel as L
from ..loop.ahead import submit as submit_ahead
from ..loop.steps import PythonSteps
from .buffers import Recycler
from .coverage import unsupported
from .plant import pack_plant
# which loop takes a run (numba-free, so that a run on the Python loop never imports this
# module): re-exported here, where callers have always found them
from .planning import EXECUTORS, MIN_STEPS, Plan, kind_of, plan, wanted  # noqa: F401

__all__ = ["CompiledSteps", "Plan", "plan", "executor_for", "choose", "wanted", "unsupported", "check_cache", "EXECUTORS"]

#: hysteresis memory capacity of the compiled wire (reversal points; the Python plant's is a list)
CAPACITY = 1 << 16

_PLANT_COLS = {"displacement": L.O_D, "temperature": L.O_T, "displacement_true": L.O_DT,
               "temperature_true": L.O_TT, "current": L.O_CUR, "martensite_fraction": L.O_XI,
               "voltage_recorded": L.O_VREC, "current_recorded": L.O_CREC,
               "reference_recorded": L.O_RREC}
_CTRL_COLS = {"voltage": L.O_V, "duty": L.O_DUTY, "temperature_cmd": L.O_TC,
              "model_prediction": L.O_PRED, "model_error": L.O_ERR, "rate_model_error": L.O_RERR,
              "temperature_ff": L.O_TFF, "voltage_ff": L.O_VFF, "pos_pid_p": L.O_QP,
              "pos_pid_i": L.O_QI, "pos_pid_d": L.O_QD, "bound_above": L.O_ABOVE}
_NOT_FINITE = "reading is not finite (sensor dropout)"
_JUMP = "jumped faster than physics allows"
_STUCK = "reading stuck while the drive changed (sensor stuck)"
#: trip code -> (channel, the Safety attribute holding the limit or the limit itself, what)
TRIPS = {
    L.T_VNAN: ("voltage", "finite", "command is not a number"),
    L.T_TNAN: ("temperature", "finite", _NOT_FINITE),
    L.T_DNAN: ("displacement", "finite", _NOT_FINITE),
    L.T_RANGE: ("temperature", "sensor_range_c", "reading outside the sensor's physical range "
                "(open thermocouple?)"),
    L.T_TMAX: ("temperature", "max_temperature_c", "above max_temperature_c"),
    L.T_DMAX: ("displacement", "displacement_max_mm", "above displacement_max_mm"),
    L.T_DMIN: ("displacement", "displacement_min_mm", "below displacement_min_mm"),
    L.T_IMAX: ("current", "max_current_a", "above max_current_a"),
    L.T_PMAX: ("power", "max_power_w", "above max_power_w"),
    L.T_TJUMP: ("temperature", "max_temperature_jump_c", _JUMP),
    L.T_DJUMP: ("displacement", "max_displacement_jump_mm", _JUMP),
    L.T_TSTUCK: ("temperature", "stuck_s", _STUCK),
    L.T_DSTUCK: ("displacement", "stuck_s", _STUCK),
}


# -- numba's cache across files -----------------------------------------------------------------

_LOOP = (_loop_kernel, _loop_kp, _loop_kppi, _loop_oracle, _loop_faults, _loop_block)
_SOURCES = (*(Path(m.__file__) for m in _LOOP), Path(W.__file__),
            Path(W.__file__).parent / "_wire_parts.py",
            Path(__file__).parent.parent / "models" / "_kernels.py",
            Path(__file__).parent.parent / "models" / "_kp_columns.py")


def check_cache() -> None:
    """Flush the loop kernels' on-disk numba cache when any source file they call into has
    changed (numba checks only a function's own file): a stamp named by the sources' hash sits
    in the cache folder."""
    h = hashlib.sha256()
    for p in _SOURCES:
        try:
            h.update(p.read_bytes())
        except OSError:
            return
    fp = h.hexdigest()[:16]
    funcs = [f for mod in _LOOP for f in vars(mod).values()
             if getattr(f, "_cache", None) is not None and hasattr(f, "py_func")]
    try:
        folder = Path(funcs[0]._cache.cache_path)
        stamp = folder / f"smaexp-loop-{fp}.stamp"
        if stamp.exists():
            return
        for f in funcs:
            f._cache.flush()
        for old in folder.glob("smaexp-loop-*.stamp"):
            old.unlink()
        stamp.write_text("the numba cache of smaexp.compiled._loop_* matches these sources\n")
    except (OSError, AttributeError, IndexError):
        return


check_cache()


# -- which executor: smaexp.compiled.planning (what is covered: smaexp.compiled.coverage) -----

def executor_for(p: Plan, plant, controller, safety, stop, dt, pacer=None):
    """The executor that :func:`plan` chose."""
    if p.name == "compiled":
        return CompiledSteps(plant, controller, safety, stop, dt)
    return PythonSteps(plant, controller, safety, stop, dt, pacer)


def choose(plant, controller, safety, stop, dt, *, pacer=None, want: str | None = None,
           n_steps: int | None = None):
    """:func:`plan` and :func:`executor_for` in one: ``(executor, name, reason)``, the reason
    why the Python loop runs it or None."""
    p = plan(plant, controller, safety, pacer=pacer, want=want, n_steps=n_steps)
    return executor_for(p, plant, controller, safety, stop, dt, pacer), p.name, p.why


# -- the executor -------------------------------------------------------------------------------

def _normals(rng, count: int) -> list[np.ndarray]:
    """``count`` chunks of BLOCK standard normals from ``rng``, as the Python sensor draws them."""
    return [rng.standard_normal(BLOCK) for _ in range(count)]


def _f(x) -> float:
    return math.nan if x is None else float(x)


class CompiledSteps:
    """The compiled executor (module docstring); ``chunk``: steps per call the loop may ask;
    ``block_rows``: the block the session asks the loop for (a block costs about 0.1 ms of
    Python around it: the reference's evaluation, the columns, the sinks' calls)."""

    chunk = 1 << 20
    #: 32768, not 16384: a 601 s PI sine's loop 0.237 -> 0.207 s (medians of 6 interleaved
    #: processes, lower in 5; 65536: 0.244 -> 0.218, lower in 6 of 6), the adaptive KP's the same
    #: within the noise (lower in 3 of 6 either way); peak memory 5-30 MB more
    block_rows = 32768
    #: the next block's reference and normals are made on a helper thread while a block runs
    #: (smaexp.loop.ahead)
    prefetch = True
    _no_rows = np.zeros((0, 5))

    def __init__(self, plant, controller, safety, stop, dt: float):
        why = unsupported(plant, controller, safety)
        if why is not None:
            raise ValueError(f"the compiled executor cannot run this: {why}")
        self.plant, self.controller, self.safety, self.stop = plant, controller, safety, stop
        self.dt = float(dt)
        drive_channels = tuple(getattr(plant, "drive_channels", ()))
        self.plant_names = [c.name for c in plant.channels]
        self.ctrl_names = (["voltage"] + [c.name for c in drive_channels]
                           + [c.name for c in controller.channels])
        pid = self._pid()
        pid_keys = pid._keys if pid is not None else None
        cols = dict(_CTRL_COLS)
        if pid_keys is not None:
            cols.update(zip(pid_keys, (L.O_P, L.O_I, L.O_DD)))
        self._cols = [(n, _PLANT_COLS[n]) for n in self.plant_names] + [(n, cols[n]) for n in self.ctrl_names]
        self.end: str | None = None
        self.behind: str | None = None
        self._bufs = Recycler((L.NCOL, 4096))  # the rows' buffers, taken back from the sinks
        self._out = self._bufs.get()
        self._n = 0

    def _pid(self):
        c = self.controller
        if isinstance(c, (DisplacementPID, TemperaturePID)):
            return c
        return getattr(c, "temp_pid", None)

    # -- start: the Python components' state into arrays ---------------------------------------

    def start(self, seed: int | None) -> None:
        p, c, s = self.plant, self.controller, self.safety
        meas = p.reset(seed=seed)
        self._ahead: list = [None, None]  # chunks of normals drawn ahead, per sensor
        c.reset()
        pack_plant(self, meas, CAPACITY)
        self._pack_safety(s)
        self._pack_controller(c)

    def _pack_safety(self, s: Safety) -> None:
        rng = s.sensor_range_c
        self.sf = np.array([s.max_voltage_v, _f(s.max_temperature_c), _f(s.max_current_a),
                            _f(s.max_power_w), _f(s.displacement_min_mm), _f(s.displacement_max_mm),
                            _f(rng[0] if rng else None), _f(rng[1] if rng else None), _f(s.stuck_s),
                            s.stuck_dv_v, _f(s.max_temperature_jump_c),
                            _f(s.max_displacement_jump_mm)], dtype=np.float64)
        ss = np.zeros(11)
        ss[L.G_TRIP] = 1.0 if s.trip is not None else 0.0
        ss[L.G_CLAMPED] = s.clamped
        if s._prev:
            ss[L.G_HASPREV] = 1.0
            ss[L.G_PT], ss[L.G_PD] = s._prev["temperature"], s._prev["displacement"]
            if s._since:
                ss[L.G_ST], ss[L.G_SD] = s._since["temperature"], s._since["displacement"]
                ss[L.G_VT0:L.G_VT1 + 1] = s._vrange["temperature"]
                ss[L.G_VD0:L.G_VD1 + 1] = s._vrange["displacement"]
        self.ss = ss
        self.trip = np.zeros(3)

    def _pack_controller(self, c) -> None:
        from .pack import pack_controller
        pack_controller(self, c)

    # -- the protocol --------------------------------------------------------------------------

    def _draw(self, m: int) -> None:
        """At least ``m`` normals ahead for each sensor, drawn BLOCK at a time from its own
        Generator exactly as the Python sensor draws them (the chunks drawn ahead first, see
        :meth:`_draw_ahead`, then more if they are not enough: the Generator's order)."""
        for j in range(len(self._rngs)):  # (a replay has no sensors)
            z, i = self.z[j], int(self.zi[j])
            if z.size - i >= m:
                continue
            parts = [z[i:]]
            have = z.size - i
            drawn, self._ahead[j] = self._ahead[j], None
            if drawn is not None:
                chunks = drawn.result()
                parts += chunks
                have += BLOCK * len(chunks)
            while have < m:
                parts.append(self._rngs[j].standard_normal(BLOCK))
                have += BLOCK
            self.z[j] = np.concatenate(parts)
            self.zi[j] = 0

    def _draw_ahead(self, m: int, m_next: int) -> None:
        """The chunks the next block (``m_next`` steps after these ``m``) will need, drawn on the
        helper thread while this block runs (:mod:`smaexp.loop.ahead`); one batch at a time
        per sensor, taken by :meth:`_draw` before it draws anything itself, so each Generator
        gives the same numbers in the same order."""
        for j in range(len(self._rngs)):
            if self._ahead[j] is not None:
                continue
            short = (m_next + 1) - (self.z[j].size - int(self.zi[j]) - m)
            if short > 0:
                self._ahead[j] = submit_ahead(_normals, self._rngs[j], -(-short // BLOCK))

    def run(self, k: int, ref: np.ndarray, i: int, m: int) -> int:
        if m <= 0:
            return 0
        self._draw(m + 1)
        if self.prefetch:
            self._draw_ahead(m, self.block_rows)
        need = self._n + m + 1
        if need > self._out.shape[1]:
            self._bufs.resize((L.NCOL, max(need, 2 * self._out.shape[1])))
            out = self._bufs.get()
            out[:, :self._n] = self._out[:, :self._n]
            self._out = out
        if self._w is not None:
            self._w.ensure(m)
        w = self._w
        n, end = _loop_block.run_steps(
            k, m, self.dt, ref, i, self.stop.signal is not None, self.par, self.st, self.mem,
            self.sen, self.sy, self.z[0], self.z[1], self.zi, self.mv,
            self.kind, self.pp, self.ps, self.sf, self.ss, self.trip, self.cp, self.cs,
            *self.kp_arrays, *self.glo_arrays, *self.kppi_arrays, self.ft, self.ev, self.cf,
            self.replay.rows(k, m) if self.replay is not None else self._no_rows, self.lg, self.lgs,
            w.t if w else self._no_wt, w.rows if w else self._no_wrows, self.wn,
            self._out, self._n)
        self._n += n
        if w is not None:
            w.flush(self.controller, self.wn)
        if end == L.E_INTERRUPT:
            self.end = "interrupt"
        elif end == L.E_TRIP:
            self.end = "trip"
        elif end == L.E_FULL:  # the rows so far are taken (the run fails with them kept)
            raise RuntimeError(f"the compiled wire's hysteresis memory is full ({self.mem.shape[0]} "
                               f"reversal points, smaexp.compiled.executor.CAPACITY); "
                               f"outputs.executor: python has no such limit")
        if self.trip[0] != 0.0 and self.safety.trip is None:
            self._record_trip()
        return n

    def _record_trip(self) -> None:
        s = self.safety
        code, t, value = int(self.trip[0]), float(self.trip[1]), float(self.trip[2])
        channel, limit, what = TRIPS[code]
        if limit != "finite":
            limit = getattr(s, limit)
            limit = list(limit) if isinstance(limit, tuple) else limit
        s._trip(t, channel, value, limit, what)

    def buffered(self) -> int:
        """Complete rows taken since the last :meth:`take`."""
        return self._n

    def take(self) -> tuple[int, dict[str, np.ndarray]]:
        n = self._n
        out = self._out
        cols = {name: out[c, :n] for name, c in self._cols}  # views: the buffer is handed over
        self._out = self._bufs.get()  # (one no sink holds any more, or a new one)
        self._n = 0
        self._sync()
        return n, cols

    def _sync(self) -> None:
        from .pack import sync_back
        sync_back(self)

    def fault_row(self) -> bool:
        o = self._out[:, self._n]
        o[:] = math.nan
        o[L.O_V] = 0.0
        duty = self.plant.drive(0.0).get("duty") if getattr(self.plant, "drive_channels", ()) else None
        if duty is not None:
            o[L.O_DUTY] = duty
        self._n += 1
        return True

    def drive_zero(self) -> None:
        """As :meth:`PythonSteps.drive_zero` (the Python plant, whose state the compiled loop does
        not advance, gets 0 V; nothing is recorded)."""
        try:
            self.plant.step(0.0, self.dt)
        except Exception:  # noqa: BLE001 - the run is already ending for another reason
            pass
