"""The fixed-step loop: reference -> controller -> safety -> plant -> sinks.

Timing convention (zero-order hold): row ``k`` of the dataset holds, at ``t_k = k dt``, the
reference ``r(t_k)``, the measurement taken at ``t_k`` (from ``reset`` for k = 0, else from the
previous plant step), and the command computed from them, which the plant then applies over
``[t_k, t_k + dt)``. A run of ``duration`` has ``n = round(duration / dt)`` rows.

Cost: the loop body is plain Python; plants and controllers return fresh dicts, which the loop
keeps and turns into column arrays once per block (cheaper than per-sample appends). Blocks go
to the sinks every ``block_rows`` steps and at least every ``max_block_wall_s`` of wall time.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..protocols import Channel, Controller, Plant, PlantFault, Sink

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
    drive = tuple(getattr(plant, "drive_channels", ()))  # a PWM rig's duty, recorded with the command
    chans = [TIME, ref, *plant.channels, VOLTAGE, *drive, *controller.channels]
    names = [c.name for c in chans]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"channel names collide: {sorted(dup)}")
    return chans


def run_loop(*, reference: np.ndarray, dt: float, plant: Plant, controller: Controller,
             safety: Any, sinks: Sequence[Sink], seed: int | None,
             stop: StopFlag | None = None, block_rows: int = 1000, max_block_wall_s: float = 0.1,
             on_block: Callable[[int, int], None] | None = None, pace: float | None = None,
             pacer: Any = None) -> LoopResult:
    """Run ``len(reference)`` steps. Sinks must already be open (with :func:`channels_of`'s
    columns); the caller closes them.

    ``safety.check(t, meas, voltage) -> voltage`` may return 0 and set ``safety.trip``; the trip
    ends the run (aborted) after the zero-voltage row has been recorded.

    ``pace`` ties simulated time to the wall clock (1.0 = real time, 10 = ten times faster,
    None = as fast as possible); it is checked every 64 steps.

    Real-time plants (a rig): ``pacer`` (:class:`smaexp.run.realtime.Pacer`) starts each step
    at its absolute deadline; a missed-deadline burst ends the run like an interrupt (that
    step commands 0 V). A :class:`~smaexp.protocols.PlantFault` from the plant (a link fault)
    ends the run ``aborted``: a last row at the next step records NaN readings (no sample came)
    and 0 V (none if the fault came after the last step). The plant's ``drive(voltage)`` channels are recorded with each command, and its
    ``close()`` is called when the loop ends, whatever the outcome.
    """
    n = len(reference)
    ref = reference.tolist()
    stop = stop or StopFlag()
    plant_names = [c.name for c in plant.channels]
    drive = getattr(plant, "drive", None) if getattr(plant, "drive_channels", ()) else None
    ctrl_names = ["voltage"] + [c.name for c in getattr(plant, "drive_channels", ())] \
        + [c.name for c in controller.channels]
    check = safety.check if safety is not None else None

    metas: list[dict] = []
    cmds: list[dict] = []
    status, reason, interrupt = "completed", None, None
    k0 = k = 0
    t_start = time.perf_counter()
    t_block = t_start
    block = max(1, int(block_rows))
    step_c = controller.step
    step_p = plant.step
    wall_mask = 0 if pacer is not None else 63  # live: blocks go out by wall time at every step

    def emit(now: float) -> None:
        nonlocal metas, cmds, k0, t_block
        _emit(sinks, k0, k, dt, ref, metas, cmds, plant_names, ctrl_names)
        metas, cmds, k0, t_block = [], [], k, now
        if on_block is not None:
            on_block(k, n)

    try:
        meas = plant.reset(seed=seed)
        controller.reset()
        t_start = t_block = time.perf_counter()
        if pacer is not None:
            pacer.start()
        while k < n:
            t = k * dt
            behind = pacer.wait(k) if pacer is not None else None
            cmd = step_c(t, ref[k], meas, dt)
            if check is not None:
                v = check(t, meas, cmd["voltage"])
                if v != cmd["voltage"]:
                    cmd = dict(cmd)
                    cmd["voltage"] = v
            if stop.signal is not None:  # interrupted: this step commands 0 V, then the run ends
                cmd = dict(cmd)
                cmd["voltage"] = 0.0
                status, reason, interrupt = "aborted", f"interrupted by {stop.signal}", stop.signal
            elif behind is not None:  # a missed-deadline burst: this step commands 0 V, then the run ends
                cmd = dict(cmd)
                cmd["voltage"] = 0.0
                status, reason = "aborted", behind
            if drive is not None:
                cmd = {**cmd, **drive(cmd["voltage"])}
            metas.append(meas)
            cmds.append(cmd)
            k += 1
            if interrupt is not None or behind is not None:
                break
            if check is not None and safety.trip is not None:
                status, reason = "aborted", safety.trip["reason"]
                break
            meas = step_p(cmd["voltage"], dt)
            if k - k0 >= block:
                emit(time.perf_counter())
            elif (k & wall_mask) == 0:  # every 64 steps (paced: every step): pacing, blocks by wall time
                now = time.perf_counter()
                if pace is not None:
                    ahead = k * dt / pace - (now - t_start)
                    if ahead > 0:
                        time.sleep(min(ahead, max_block_wall_s))
                        now = time.perf_counter()
                if now - t_block >= max_block_wall_s:
                    emit(now)
    except PlantFault as exc:  # the rig's link failed: no sample for step k; record it at 0 V
        status, reason = "aborted", str(exc)
        if k < n and len(metas) == len(cmds):
            metas.append(dict.fromkeys(plant_names, math.nan))
            cmds.append({**dict.fromkeys(ctrl_names, math.nan), "voltage": 0.0,
                         **(drive(0.0) if drive is not None else {})})
            k += 1
    except KeyboardInterrupt as exc:  # a second signal: stop at once, keep what is buffered
        interrupt = str(exc) or "SIGINT"
        status, reason = "aborted", f"interrupted by {interrupt} (cleanup skipped)"
    except Exception as exc:  # a component failed: the run failed, the data so far is kept
        status, reason = "failed", f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t_start
    if status != "completed":
        _drive_zero(step_p, dt)
    close = getattr(plant, "close", None)
    if close is not None:  # hardware: drive 0 and release it (a rig's port)
        try:
            close()
        except Exception as exc:  # noqa: BLE001 - a run that ended otherwise keeps its first reason
            if status == "completed":
                status, reason = "failed", f"closing the plant: {type(exc).__name__}: {exc}"
    if k > k0:
        try:
            emit(time.perf_counter())
        except Exception as exc:  # a sink that failed in the loop fails here again: keep the first reason
            if status == "completed" or reason is None:
                status, reason = "failed", f"{type(exc).__name__}: {exc}"
    return LoopResult(status=status, reason=reason, n_steps=k, wall_s=wall,
                      trip=getattr(safety, "trip", None), interrupt=interrupt, dt=dt)


def _drive_zero(step_p, dt: float) -> None:
    """Apply 0 V once more after a run that did not complete (a trip, an interrupt, a failure):
    the last recorded command was 0 V (or the run failed) and the plant must get it too; on a
    live rig this is what switches the heater off. Its measurement is not recorded."""
    try:
        step_p(0.0, dt)
    except Exception:  # noqa: BLE001 - the run is already ending for another reason
        pass


def _emit(sinks, k0, k1, dt, ref, metas, cmds, plant_names, ctrl_names) -> None:
    k1 = k0 + min(len(metas), len(cmds), k1 - k0)  # an interrupt may land between two appends
    metas, cmds = metas[:k1 - k0], cmds[:k1 - k0]
    steps = np.arange(k0, k1, dtype=np.int64)
    block: dict[str, np.ndarray] = {"t": steps * dt, "reference": np.asarray(ref[k0:k1], dtype=np.float64)}
    for name in plant_names:
        block[name] = np.array([m[name] for m in metas], dtype=np.float64)
    for name in ctrl_names:
        block[name] = np.array([c[name] for c in cmds], dtype=np.float64)
    block["step"] = steps
    for s in sinks:
        s.write(block)
