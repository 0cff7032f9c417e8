"""The fixed-step loop: reference -> controller -> safety -> plant -> sinks.

Timing convention (zero-order hold): row ``k`` of the dataset holds, at ``t_k = k dt``, the
reference ``r(t_k)``, the measurement taken at ``t_k`` (from ``reset`` for k = 0, else from the
previous plant step), and the command computed from them, which the plant then applies over
``[t_k, t_k + dt)``. A run of ``duration`` has ``n = round(duration / dt)`` rows.

Structure (memory flat in run length): the run goes in blocks of at most ``block_rows`` steps.
For each block the loop evaluates the reference over the block (:mod:`smaexp.run.reference`),
has an *executor* take the steps, and hands the block's columns to the sinks; nothing that
grows with the run is kept. The executor runs up to 64 steps per call; between calls the loop
paces against the wall clock (``pace``) and ends a block early once ``max_block_wall_s`` of
wall time has passed, so sinks see data at least that often. :class:`PythonSteps` is the
executor: one Python call of the controller, the safety check and the plant per step (its
plants and controllers return fresh dicts, kept until the block is handed over and turned into
column arrays then, which is cheaper than per-sample appends to arrays). Another executor (a
compiled one) offers the same ``start``/``run``/``take``/``drive_zero`` methods.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..protocols import Channel, Controller, Plant, Sink
from .reference import NonFiniteReference, as_reference, first_not_finite

TIME = Channel("t", "s", "time", "time since the start of the run")
REFERENCE = Channel("reference", "", "reference", "the reference signal the controller tracks")
VOLTAGE = Channel("voltage", "V", "command", "voltage applied to the wire (after safety)")


@dataclass
class LoopResult:
    """How the loop ended. Ending at the spec's duration (``completed``) and ending early
    (``aborted``: a safety ``trip`` or an ``interrupt``; ``failed``: a component raised, with
    the ``reason``) are kept apart, as Gymnasium keeps truncated and terminated apart."""

    status: str                      # completed | aborted | failed
    reason: str | None
    n_steps: int
    wall_s: float
    trip: dict[str, Any] | None = None
    interrupt: str | None = None
    dt: float = 0.0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second."""
        return (self.n_steps * self.dt / self.wall_s) if self.wall_s > 0 else math.inf


class StopFlag:
    """Set from a signal handler; read by the loop once per step."""

    def __init__(self) -> None:
        self.signal: str | None = None
        self.count = 0

    def set(self, name: str) -> None:
        self.count += 1
        self.signal = self.signal or name


class interrupts:
    """Context manager: SIGINT/SIGTERM ask the loop to stop after the current step.

    A second signal raises ``KeyboardInterrupt`` so the caller skips the rest of the cleanup
    (the part files already written stay readable).
    """

    def __init__(self, flag: StopFlag):
        self.flag = flag
        self._old: dict[int, Any] = {}

    def _handler(self, signum, frame):
        name = signal.Signals(signum).name
        self.flag.set(name)
        if self.flag.count >= 2:
            raise KeyboardInterrupt(name)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handler)
        return self.flag

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        return False


def channels_of(reference_unit: str, plant: Plant, controller: Controller) -> list[Channel]:
    """The dataset's columns: t, reference, the plant's, voltage, then the controller's extras."""
    ref = Channel(REFERENCE.name, reference_unit, REFERENCE.role, REFERENCE.description)
    chans = [TIME, ref, *plant.channels, VOLTAGE, *controller.channels]
    names = [c.name for c in chans]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"channel names collide: {sorted(dup)}")
    return chans


class PythonSteps:
    """The Python block executor (the reference implementation of a step).

    ``start(seed)`` resets the plant and the controller; ``run(k, ref, i, m)`` takes up to
    ``m`` steps from step ``k`` with the reference values ``ref[i:i + m]`` and returns how many
    it took (fewer when the run ends there: ``end`` is then ``"interrupt"`` or ``"trip"``);
    ``take()`` returns the rows taken since the last call as columns; ``drive_zero()`` applies
    0 V once more (see :func:`_drive_zero`). Each row holds the measurement the step started
    from and the command computed from it (the timing convention of the module docstring).
    """

    def __init__(self, plant: Plant, controller: Controller, safety: Any, stop: StopFlag, dt: float):
        self.plant, self.controller, self.safety, self.stop = plant, controller, safety, stop
        self.dt = dt
        self.plant_names = [c.name for c in plant.channels]
        self.ctrl_names = ["voltage"] + [c.name for c in controller.channels]
        self.end: str | None = None
        self._metas: list[dict] = []
        self._cmds: list[dict] = []

    def start(self, seed: int | None) -> None:
        self.meas = self.plant.reset(seed=seed)
        self.controller.reset()

    def run(self, k: int, ref: np.ndarray, i: int, m: int) -> int:
        dt, stop, safety = self.dt, self.stop, self.safety
        step_c, step_p = self.controller.step, self.plant.step
        check = safety.check if safety is not None else None
        keep_meas, keep_cmd = self._metas.append, self._cmds.append
        meas = self.meas
        k_start = k
        for r in ref[i:i + m].tolist():
            t = k * dt
            cmd = step_c(t, r, meas, dt)
            if check is not None:
                v = check(t, meas, cmd["voltage"])
                if v != cmd["voltage"]:
                    cmd = dict(cmd)
                    cmd["voltage"] = v
            if stop.signal is not None:  # interrupted: this step commands 0 V, then the run ends
                cmd = dict(cmd)
                cmd["voltage"] = 0.0
                self.end = "interrupt"
            keep_meas(meas)
            keep_cmd(cmd)
            k += 1
            if self.end is not None:
                break
            if check is not None and safety.trip is not None:
                self.end = "trip"
                break
            meas = step_p(cmd["voltage"], dt)
        self.meas = meas
        return k - k_start

    def take(self) -> tuple[int, dict[str, np.ndarray]]:
        metas, cmds = self._metas, self._cmds
        n = min(len(metas), len(cmds))  # an interrupt may land between the two appends
        cols = {name: np.array([m[name] for m in metas[:n]], dtype=np.float64) for name in self.plant_names}
        for name in self.ctrl_names:
            cols[name] = np.array([c[name] for c in cmds[:n]], dtype=np.float64)
        self._metas, self._cmds = [], []
        return n, cols

    def drive_zero(self) -> None:
        _drive_zero(self.plant.step, self.dt)


def run_loop(*, reference, dt: float, plant: Plant, controller: Controller,
             safety: Any, sinks: Sequence[Sink], seed: int | None, n_steps: int | None = None,
             stop: StopFlag | None = None, block_rows: int = 1000, max_block_wall_s: float = 0.1,
             on_block: Callable[[int, int], None] | None = None, pace: float | None = None,
             executor: Any = None) -> LoopResult:
    """Run ``n_steps`` steps (default: ``len(reference)``). Sinks must already be open (with
    :func:`channels_of`'s columns); the caller closes them.

    ``reference`` is a signal (:mod:`smaexp.signals`, evaluated block by block at ``k dt``;
    ``n_steps`` required) or an array of the run's reference values. A value that is not
    finite fails the run (see :mod:`smaexp.run.reference`; the session proves it finite
    before the run starts).

    ``safety.check(t, meas, voltage) -> voltage`` may return 0 and set ``safety.trip``; the trip
    ends the run (aborted) after the zero-voltage row has been recorded.

    ``pace`` ties simulated time to the wall clock (1.0 = real time, 10 = ten times faster,
    None = as fast as possible); it is checked every 64 steps. ``executor`` takes the steps
    (default :class:`PythonSteps` over ``plant``, ``controller`` and ``safety``).
    """
    refs = as_reference(reference, dt, n_steps)
    n = refs.n
    stop = stop or StopFlag()
    ex = executor if executor is not None else PythonSteps(plant, controller, safety, stop, dt)
    ex.start(seed)

    status, reason, interrupt = "completed", None, None
    block = max(1, int(block_rows))
    k = 0                      # steps taken
    emitted = 0                # steps handed to the sinks
    r, r0 = np.zeros(0), 0     # the current block's reference values, from step r0
    t_start = time.perf_counter()
    t_block = t_start

    def emit() -> None:  # the rows taken since the last call (all in the current block)
        nonlocal emitted, t_block
        rows, cols = ex.take()
        k0, k1 = emitted, emitted + rows
        emitted, t_block = k1, time.perf_counter()
        if rows:
            _emit(sinks, k0, k1, dt, r[k0 - r0:k1 - r0], cols)
            if on_block is not None:
                on_block(k1, n)

    try:
        while k < n:
            k1 = min(k + block, n)
            r, r0 = refs.values(k, k1), k
            bad = first_not_finite(r)
            if bad is not None:  # run up to it, then fail
                k1 = k + bad
            while k < k1:  # up to the next multiple of 64 steps per call
                k += ex.run(k, r, k - r0, min(((k >> 6) + 1) << 6, k1) - k)
                if ex.end is not None:
                    break
                now = time.perf_counter()
                if pace is not None:  # every 64 steps: pacing, and blocks by wall time
                    ahead = k * dt / pace - (now - t_start)
                    if ahead > 0:
                        time.sleep(min(ahead, max_block_wall_s))
                        now = time.perf_counter()
                if now - t_block >= max_block_wall_s:
                    break
            emit()
            if ex.end is not None:
                break
            if bad is not None:
                raise NonFiniteReference(k * dt)
        if ex.end == "interrupt":
            interrupt = stop.signal
            status, reason = "aborted", f"interrupted by {interrupt}"
        elif ex.end == "trip":
            status, reason = "aborted", safety.trip["reason"]
    except KeyboardInterrupt as exc:  # a second signal: stop at once, keep what is buffered
        interrupt = str(exc) or "SIGINT"
        status, reason = "aborted", f"interrupted by {interrupt} (cleanup skipped)"
    except Exception as exc:  # a component failed: the run failed, the data so far is kept
        status, reason = "failed", f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t_start
    if status != "completed":
        ex.drive_zero()
    try:
        emit()  # rows taken since the last block (a failure or a second signal in mid-block)
    except Exception as exc:  # a sink failing now: keep the first reason
        if status == "completed" or reason is None:
            status, reason = "failed", f"{type(exc).__name__}: {exc}"
    return LoopResult(status=status, reason=reason, n_steps=emitted, wall_s=wall,
                      trip=getattr(safety, "trip", None), interrupt=interrupt, dt=dt)


def _drive_zero(step_p, dt: float) -> None:
    """Apply 0 V once more after a run that did not complete (a trip, an interrupt, a failure):
    the last recorded command was 0 V (or the run failed) and the plant must get it too; on a
    live rig this is what switches the heater off. Its measurement is not recorded."""
    try:
        step_p(0.0, dt)
    except Exception:  # noqa: BLE001 - the run is already ending for another reason
        pass


def _emit(sinks, k0: int, k1: int, dt: float, ref: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    steps = np.arange(k0, k1, dtype=np.int64)
    block: dict[str, np.ndarray] = {"t": steps * dt, "reference": ref}
    block.update(cols)
    block["step"] = steps
    for s in sinks:
        s.write(block)
