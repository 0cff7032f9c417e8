"""Pacing the loop to the wall clock, for plants that live in real time (a rig on a serial link).

Absolute deadlines, as ros2_control's controller manager paces its update loop: step ``k`` is
due at ``t0 + k dt`` on the monotonic clock (``t0``: when :meth:`Pacer.start` is called), never
at "the previous step + dt", so a late step does not push every later one back: the loop
catches up (runs the next steps without sleeping) and the run keeps its length and its rate.

Each step's *lateness* is how long after its deadline it started (>= 0: the pacer sleeps until
the deadline and re-reads the clock). A step is *late* when its lateness exceeds ``late_s``
(default half a step); ``max_late_steps`` late steps in a row (a missed-deadline burst: the
loop has fallen behind and is not catching up) end the run: :meth:`Pacer.wait` returns the
reason, and the runner records that step with 0 V and stops. *Jitter* is how far the interval
between two consecutive step starts is from ``dt``.

Memory is fixed whatever the run's length (a 24 h run at 100 Hz is 8.6 M steps): counters and
two :class:`Histogram` s with fixed bins, no per-step lists.

The paced loop must not wait on the disk either: writing a Parquet part and the heartbeat
meta.json fsyncs both, which can take tens of milliseconds on a busy disk (measured: a 78 ms
stall at the first flush of a 100 Hz run on a loaded machine). :class:`OffloadedSink` moves a
sink's writes to a worker thread (pyarrow and fsync release the GIL); its errors still stop
the run.
"""

from __future__ import annotations

import dataclasses
import queue
import threading
import time
from typing import Any, Callable

from ..histogram import Histogram


class Pacer:
    """Sleep until each step's absolute deadline; measure lateness and jitter (module docstring).

    ``clock`` and ``sleep`` are injectable for tests (defaults: ``time.monotonic``,
    ``time.sleep``).
    """

    def __init__(self, dt: float, *, late_s: float | None = None, max_late_steps: int = 10,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], Any] = time.sleep):
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt!r}")
        if not max_late_steps >= 1:
            raise ValueError(f"max_late_steps must be >= 1, got {max_late_steps!r}")
        self.dt = float(dt)
        self.late_s = 0.5 * self.dt if late_s is None else float(late_s)
        self.max_late_steps = int(max_late_steps)
        self._clock = clock
        self._sleep = sleep
        self.lateness = Histogram()
        self.jitter = Histogram()
        self.t0: float | None = None
        self.steps = 0
        self.late_steps = 0
        self.longest_late_run = 0
        self._run = 0
        self._first: float | None = None
        self._prev: float | None = None
        self._prev_k = -2

    def start(self) -> None:
        """Step 0 is due now."""
        self.t0 = self._clock()

    def wait(self, k: int) -> str | None:
        """Sleep until step ``k``'s deadline; returns None, or the reason to stop when this step
        completes a burst of ``max_late_steps`` late steps."""
        if self.t0 is None:
            self.start()
        deadline = self.t0 + k * self.dt
        now = self._clock()
        while now < deadline:
            self._sleep(deadline - now)
            now = self._clock()
        late = now - deadline
        self.lateness.add(late)
        if self._prev is not None and k == self._prev_k + 1:
            self.jitter.add(abs(now - self._prev - self.dt))
        if self._first is None:
            self._first = now
        self._prev, self._prev_k = now, k
        self.steps += 1
        if late > self.late_s:
            self.late_steps += 1
            self._run += 1
            if self._run > self.longest_late_run:
                self.longest_late_run = self._run
            if self._run >= self.max_late_steps:
                return (f"real-time: {self._run} steps in a row started more than "
                        f"{self.late_s * 1e3:.3g} ms after their deadlines (the last {late * 1e3:.1f} ms "
                        f"late): the loop cannot keep dt = {self.dt * 1e3:.3g} ms")
        else:
            self._run = 0
        return None

    def summary(self) -> dict[str, Any]:
        """The ``realtime`` block of meta.json (times in ms, rounded to 1 us)."""
        def ms(s: float | None) -> float | None:
            return None if s is None else round(s * 1e3, 3)

        span = (self._prev - self._first) if self._prev is not None and self._first is not None else 0.0
        return {
            "clock": "monotonic",
            "rate_hz": round(1.0 / self.dt, 6),
            "achieved_hz": round((self.steps - 1) / span, 6) if self.steps > 1 and span > 0 else None,
            "steps": self.steps,
            "late_ms": ms(self.late_s),
            "late_steps": self.late_steps,
            "longest_late_run": self.longest_late_run,
            "max_late_steps": self.max_late_steps,
            "max_lateness_ms": ms(self.lateness.max),
            "p50_lateness_ms": ms(self.lateness.quantile(0.5)),
            "p99_lateness_ms": ms(self.lateness.quantile(0.99)),
            "p99_jitter_ms": ms(self.jitter.quantile(0.99)),
            "max_jitter_ms": ms(self.jitter.max if self.jitter.count else None),
        }


def pacer_for(plant: Any, dt: float) -> Pacer | None:
    """A pacer for a plant that runs in real time (it has a ``realtime`` mapping of
    :class:`Pacer` keyword arguments), else None (simulations run as fast as they can, or at
    ``outputs.pace``)."""
    opts = getattr(plant, "realtime", None)
    if opts is None:
        return None
    return Pacer(dt, **dict(opts))


class OffloadedSink:
    """Writes to ``sink`` in a worker thread; see the module docstring.

    Only ``write`` goes through the wrapper (the loop's part: the caller opens and closes the
    sink itself). The data-saving sink may not fail softly: the worker's first error is raised
    by the next ``write``, and :meth:`finish` turns one that came after the last write into a
    failed run. At most ``max_pending`` blocks wait (then ``write`` waits for the disk)."""

    def __init__(self, sink: Any, max_pending: int = 1000):
        self.sink = sink
        self._queue: queue.Queue = queue.Queue(maxsize=max_pending)
        self.error: BaseException | None = None
        self._done = threading.Event()  # set when the worker has ended (see settle)
        self._thread = threading.Thread(target=self._work, daemon=True, name="sink-writer")
        self._thread.start()

    def _work(self) -> None:
        try:
            while True:
                block = self._queue.get()
                if block is None:
                    return
                if self.error is None:
                    try:
                        self.sink.write(block)
                    except BaseException as exc:  # noqa: BLE001 - handed to the loop's thread
                        self.error = exc
        finally:
            self._done.set()

    def write(self, block) -> None:
        if self.error is not None:
            raise self.error
        self._queue.put(block)

    def settle(self, timeout_s: float) -> bool:
        """Let the worker write the blocks it still has and end, for up to ``timeout_s`` (a
        second signal in the run's cleanup, which may have come in :meth:`finish` or after it);
        True once it has ended: the sink is then the caller's alone. Told by an event of its
        own, not ``Thread.join``: a join interrupted by a signal (here: in ``finish``) leaves
        CPython 3.11's thread marked stopped while it still runs (bpo-45274's handler releases
        the running thread's own lock), and the two threads then wrote the sink at once (seen:
        a part reopened after the "settled" flush, and once an abort in pyarrow)."""
        try:
            self._queue.put(None, timeout=timeout_s)  # (one more end mark than finish's is harmless)
        except queue.Full:
            return False
        return self._done.wait(timeout_s)

    def finish(self, result: Any) -> Any:
        """Wait until every block is written; ``result`` (a LoopResult), made ``failed`` if the
        worker failed after the loop's last write."""
        self._queue.put(None)
        self._thread.join()
        if self.error is None or result.status == "failed":
            return result
        if isinstance(self.error, OSError):
            raise self.error  # the disk: the session's own handling of a failed write applies
        reason = f"{type(self.error).__name__}: {self.error}"
        return dataclasses.replace(result, status="failed",
                                   reason=reason if result.reason is None else f"{result.reason}; {reason}")
