"""The fixed-step loop: reference -> controller -> safety -> plant -> sinks.

Timing convention (zero-order hold): row ``k`` of the dataset holds, at ``t_k = k dt``, the
reference ``r(t_k)``, the measurement taken at ``t_k`` (from ``reset`` for k = 0, else from the
previous plant step), and the command computed from them, which the plant then applies over
``[t_k, t_k + dt)``. A run of ``duration`` has ``n = round(duration / dt)`` rows.

Structure (memory flat in run length): the run goes in blocks of at most ``block_rows`` steps.
For each block the loop evaluates the reference over the block (:mod:`smaexp.loop.reference`),
has an *executor* take the steps, and hands the block's columns to the sinks; nothing that
grows with the run is kept. The executor runs up to 64 steps per call (one with a real-time
pacer; its ``chunk`` if it says, e.g. the compiled executor's whole block, when nothing paces
the run); between calls the loop paces against the wall clock (``pace``) and ends a block early
once ``max_block_wall_s`` of wall time has passed, so sinks see data at least that often. The
executor (:mod:`smaexp.loop.steps`; :class:`~smaexp.loop.steps.PythonSteps` by default: one Python
call of the controller, the safety check and the plant per step; :mod:`smaexp.compiled.executor`:
blocks of steps in numba) takes the steps: the reference, the sinks and the pacing stay here.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..protocols import Channel, Controller, Plant, PlantFault, Sink
from .ahead import submit as submit_ahead
from .reference import NonFiniteReference, as_reference, first_not_finite
from .steps import PythonSteps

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
    """Set from a signal handler; read by the loop once per step.

    ``held()``: a block that must be handed to every sink whole (or not at all) runs inside it;
    a second signal arriving meanwhile raises its ``KeyboardInterrupt`` when the block is done,
    so no block is written twice, lost between the executor and the sinks, or given to one sink
    and not the next."""

    def __init__(self) -> None:
        self.signal: str | None = None
        self.count = 0
        self._held = 0
        self._pending = False

    def set(self, name: str) -> None:
        self.count += 1
        self.signal = self.signal or name

    def interrupt(self) -> None:
        """What a second signal does: ``KeyboardInterrupt`` now, or when ``held()`` ends."""
        if self._held:
            self._pending = True
        else:
            raise KeyboardInterrupt(self.signal or "SIGINT")

    @contextmanager
    def held(self):
        self._held += 1
        try:
            yield
        finally:
            self._held -= 1
            if self._pending and not self._held:
                self._pending = False
                raise KeyboardInterrupt(self.signal or "SIGINT")


class interrupts:
    """Context manager: SIGINT/SIGTERM ask the loop to stop after the current step.

    A second signal raises ``KeyboardInterrupt`` (see :meth:`StopFlag.held`) so the caller
    skips the rest of the cleanup (the part files already written stay readable).
    """

    def __init__(self, flag: StopFlag):
        self.flag = flag
        self._old: dict[int, Any] = {}

    def _handler(self, signum, frame):
        self.flag.set(signal.Signals(signum).name)
        if self.flag.count >= 2:
            self.flag.interrupt()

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
    drive = tuple(getattr(plant, "drive_channels", ()))  # a PWM rig's duty, recorded with the command
    chans = [TIME, ref, *plant.channels, VOLTAGE, *drive, *controller.channels]
    names = [c.name for c in chans]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"channel names collide: {sorted(dup)}")
    return chans


#: the blocks of a run's last ``2 * block_rows`` steps halve down to this many rows (where the
#: blocks are longer): the sinks' writer thread works on a block while the next is taken, and
#: what it has left when the loop ends (the last block) is the close's to wait for
TAPER_ROWS = 1024


def block_end(k: int, n: int, block: int) -> int:
    """The end of the block of at most ``block`` steps starting at step ``k`` of ``n``: the last
    ``2 * block`` steps go in blocks of half of what is left, down to ``TAPER_ROWS``."""
    left = n - k
    if block > TAPER_ROWS and left < 2 * block:
        return k + min(left, max(TAPER_ROWS, left // 2))
    return min(k + block, n)


def run_loop(*, reference, dt: float, plant: Plant, controller: Controller,
             safety: Any, sinks: Sequence[Sink], seed: int | None, n_steps: int | None = None,
             stop: StopFlag | None = None, block_rows: int = 1000, max_block_wall_s: float = 0.1,
             on_block: Callable[[int, int], None] | None = None, pace: float | None = None,
             pacer: Any = None, executor: Any = None) -> LoopResult:
    """Run ``n_steps`` steps (default: ``len(reference)``). Sinks must already be open (with
    :func:`channels_of`'s columns); the caller closes them.

    ``reference`` is a signal (:mod:`smaexp.signals`, evaluated block by block at ``k dt``;
    ``n_steps`` required) or an array of the run's reference values. A value that is not
    finite fails the run at that step (see :mod:`smaexp.loop.reference`; the session proves the
    reference finite before the run starts).

    ``safety.check(t, meas, voltage) -> voltage`` may return 0 and set ``safety.trip``; the trip
    ends the run (aborted) after the zero-voltage row has been recorded.

    ``pace`` ties simulated time to the wall clock (1.0 = real time, 10 = ten times faster,
    None = as fast as possible); it is checked every 64 steps.

    Real-time plants (a rig): ``pacer`` (:class:`smaexp.loop.realtime.Pacer`) starts each step
    at its absolute deadline; a missed-deadline burst ends the run like an interrupt (that
    step commands 0 V). A :class:`~smaexp.protocols.PlantFault` from the plant (a link fault)
    ends the run ``aborted``: a last row at the next step records NaN readings (no sample came)
    and 0 V (none if the fault came after the last step). The plant's ``drive(voltage)``
    channels are recorded with each command, and its ``close()`` is called when the loop ends,
    whatever the outcome.

    ``executor`` takes the steps (:mod:`smaexp.loop.steps`; default
    :class:`~smaexp.loop.steps.PythonSteps` over ``plant``, ``controller``, ``safety``, ``pacer``;
    :func:`smaexp.compiled.executor.choose` picks the compiled one where it covers the run).
    """
    refs = as_reference(reference, dt, n_steps)
    n = refs.n
    stop = stop or StopFlag()
    ex = executor if executor is not None else PythonSteps(plant, controller, safety, stop, dt, pacer)
    # steps per executor call: live, blocks go out by wall time at every step; paced, every 64
    # steps; else as many as the executor likes (a compiled one: the whole block)
    chunk = 1 if pacer is not None else (64 if pace is not None else getattr(ex, "chunk", 64))

    status, reason, interrupt = "completed", None, None
    block = max(1, int(block_rows))
    k = 0                      # steps taken
    emitted = 0                # steps handed to the sinks
    r, r0 = np.zeros(0), 0     # the current block's reference values, from step r0
    t_start = t_block = time.perf_counter()

    def emit() -> None:  # the rows taken since the last call, to every sink, exactly once
        nonlocal emitted, t_block
        with stop.held():
            rows, cols = ex.take()
            if not rows:
                return
            k0, k1 = emitted, emitted + rows
            ref = r[max(k0 - r0, 0):k1 - r0]
            if ref.size < rows:  # a plant fault's row after the block's last step
                ref = np.concatenate([ref, refs.values(k1 - (rows - ref.size), k1)])
            emitted, t_block = k1, time.perf_counter()
            _emit(sinks, k0, k1, dt, ref, cols)
        if on_block is not None:
            on_block(k1, n)

    # an executor that takes whole blocks without the GIL (the compiled one): the next block's
    # reference is evaluated on a helper thread meanwhile (smaexp.loop.ahead; same values)
    next_ref = None  # (k0, k1, future of refs.values(k0, k1))
    prefetch = bool(getattr(ex, "prefetch", False)) and pacer is None and pace is None
    try:
        ex.start(seed)
        t_start = t_block = time.perf_counter()
        bad = None
        while k < n:
            k1 = block_end(k, n, block)
            if next_ref is not None and next_ref[:2] == (k, k1):
                r = next_ref[2].result()
            else:  # (none, or for a block that ended early: it starts elsewhere)
                r = refs.values(k, k1)
            r0, next_ref = k, None
            if prefetch and k1 < n:
                k2 = block_end(k1, n, block)
                next_ref = (k1, k2, submit_ahead(refs.values, k1, k2))
            bad = first_not_finite(r)
            if bad is not None:  # run up to it, then fail
                k1 = k + bad
            while k < k1:  # up to the next multiple of 64 steps per call
                k += ex.run(k, r, k - r0, min(((k // chunk) + 1) * chunk, k1) - k)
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
        elif ex.end == "behind":
            status, reason = "aborted", ex.behind
        elif ex.end == "trip":
            status, reason = "aborted", safety.trip["reason"]
    except PlantFault as exc:  # the rig's link failed: no sample for the next step; record it at 0 V
        status, reason = "aborted", str(exc)
        if emitted + ex.buffered() < n:
            ex.fault_row()
    except KeyboardInterrupt as exc:  # a second signal: stop at once, keep what is buffered
        interrupt = str(exc) or "SIGINT"
        status, reason = "aborted", f"interrupted by {interrupt} (cleanup skipped)"
    except Exception as exc:  # a component failed: the run failed, the data so far is kept
        status, reason = "failed", f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t_start
    if status != "completed":
        ex.drive_zero()
    close = getattr(plant, "close", None)
    if close is not None:  # hardware: drive 0 and release it (a rig's port)
        try:
            close()
        except Exception as exc:  # noqa: BLE001 - a run that ended otherwise keeps its first reason
            if status == "completed":
                status, reason = "failed", f"closing the plant: {type(exc).__name__}: {exc}"
    try:
        emit()  # rows taken since the last block (a fault, a failure or a second signal in mid-block)
    except Exception as exc:  # a sink failing now: keep the first reason
        if status == "completed" or reason is None:
            status, reason = "failed", f"{type(exc).__name__}: {exc}"
    return LoopResult(status=status, reason=reason, n_steps=emitted, wall_s=wall,
                      trip=getattr(safety, "trip", None), interrupt=interrupt, dt=dt)


def _emit(sinks, k0: int, k1: int, dt: float, ref: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    steps = np.arange(k0, k1, dtype=np.int64)
    block: dict[str, np.ndarray] = {"t": steps * dt, "reference": ref}
    block.update(cols)
    block["step"] = steps
    for s in sinks:
        s.write(block)
