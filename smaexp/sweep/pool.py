"""The local backend: ``-j N`` worker processes, one run at a time each.

Why its own small pool and not ``concurrent.futures.ProcessPoolExecutor``: the sweep must know
which worker runs which point (to stop exactly the runs in flight on Ctrl-C, once each, and to
name the point whose worker died), and one worker dying (a segfault, the OOM killer) must cost
that point only, not break the pool. Each worker has its own pipe; the sweep waits on the pipes
and the processes' sentinels together (:func:`multiprocessing.connection.wait`).

Start method: ``forkserver`` where the platform has it (else ``spawn``), with the worker module
preloaded in the server. Never plain ``fork``: the sweep process may hold threads (pyarrow's
pool after reading the run catalog, a Dask client) and numba's threading layers are not
fork-safe; a forked child would also inherit the sweep's signal handlers. A forkserver child is
forked from a clean single-threaded server that has already imported smaexp, so a worker
starts in milliseconds instead of a fresh interpreter's seconds.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections import deque
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from typing import Any, Callable, Sequence

from ..loop.runner import StopFlag

WORKER_MODULE = "smaexp.sweep.worker"
#: preloaded in the forkserver beside the worker: the compiled executor (numba and the loop's
#: modules, half a second of CPU), which a run no longer imports unless it takes the compiled
#: loop (smaexp.compiled.planning), and the loop itself loaded from numba's cache
#: (smaexp.compiled.preload: 0.8 s of a worker's first compiled point); done once in the server,
#: every worker has them
PRELOAD = [WORKER_MODULE, "smaexp.compiled.executor", "smaexp.compiled.preload"]


def start_method() -> str:
    return "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"


@dataclass
class _Worker:
    proc: Any
    conn: Any
    task: int | None = None   # the point index it runs
    told_stop: bool = False


@dataclass
class LocalPool:
    """Runs planned points (:class:`~smaexp.sweep.plan.PlannedPoint`) on ``jobs`` processes;
    see the module docstring."""

    jobs: int
    data_root: str
    skip_s: float | None
    method: str = field(default_factory=start_method)

    def open(self) -> None:
        """Nothing to connect: workers start as the first points are handed out."""

    def close(self) -> None:
        """Workers end with :meth:`run`."""

    def run(self, tasks: Sequence[Any], on_start: Callable[[int], None],
            on_result: Callable[[int, dict], None], stop: StopFlag) -> None:
        """Run every task unless ``stop`` is set; ``on_result(index, row)`` for each that ran
        or was stopped. A set ``stop`` stops the runs in flight (they end ``aborted``) and
        starts no more; a ``KeyboardInterrupt`` (a second signal) interrupts them again,
        which skips their cleanup, as for ``smaexp run``."""
        ctx = mp.get_context(self.method)
        if self.method == "forkserver":
            ctx.set_forkserver_preload(PRELOAD)
        pending = deque(tasks)
        workers: list[_Worker] = []

        def start() -> _Worker:
            from .worker import local_worker_main

            mine, theirs = ctx.Pipe(duplex=True)
            proc = ctx.Process(target=local_worker_main, args=(theirs, self.data_root, self.skip_s),
                               name="smaexp-sweep-worker", daemon=True)
            proc.start()
            theirs.close()
            w = _Worker(proc, mine)
            workers.append(w)
            return w

        try:
            while pending or any(w.task is not None for w in workers):
                if stop.signal is not None:
                    pending.clear()
                    for w in workers:
                        if w.task is not None and not w.told_stop:
                            _send(w, ("stop", stop.signal))
                            w.told_stop = True
                while pending:
                    idle = next((w for w in workers if w.task is None), None)
                    if idle is None and len(workers) < self.jobs:
                        idle = start()
                    if idle is None:
                        break
                    task = pending.popleft()
                    index, loaded = task.index, task.loaded
                    idle.task = index
                    on_start(index)
                    if not _send(idle, ("run", index, loaded)):
                        self._lost(idle, workers, on_result)
                self._collect(workers, on_result, timeout=0.2)
        except KeyboardInterrupt:
            self._interrupt_again(workers, on_result)
            raise
        finally:
            for w in workers:
                _send(w, None)
            for w in workers:
                w.proc.join(timeout=5)
                if w.proc.is_alive():
                    w.proc.kill()
                    w.proc.join(timeout=5)
                w.conn.close()

    def _collect(self, workers: list[_Worker], on_result, timeout: float) -> None:
        busy = {w.conn: w for w in workers if w.task is not None}
        for obj in wait(list(busy) + [w.proc.sentinel for w in workers], timeout=timeout):
            if obj in busy:
                self._answer(busy[obj], on_result)
        for w in [w for w in workers if not w.proc.is_alive()]:
            if w.task is not None and w.conn.poll():  # it answered, then died: keep the answer
                self._answer(w, on_result)
            self._lost(w, workers, on_result)

    @staticmethod
    def _answer(w: _Worker, on_result) -> None:
        try:
            _, index, row = w.conn.recv()
        except (EOFError, OSError):
            return  # the process is gone: _lost records its point
        w.task, w.told_stop = None, False
        on_result(index, row)

    def _lost(self, w: _Worker, workers: list[_Worker], on_result) -> None:
        """A worker died: its point (if any) is recorded, another worker takes the rest."""
        w.proc.join(timeout=1)
        workers.remove(w)
        w.conn.close()
        if w.task is not None:
            code = w.proc.exitcode
            how = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
            on_result(w.task, {"run_id": None, "status": "crashed", "pid": w.proc.pid,
                               "reason": f"the worker process died ({how}) during this run"})

    def _interrupt_again(self, workers: list[_Worker], on_result) -> None:
        """A second signal: interrupt the runs in flight again (their cleanup is skipped, their
        part files stay readable) and take their answers for a few seconds."""
        for w in workers:
            if w.task is not None and w.proc.is_alive():
                try:
                    os.kill(w.proc.pid, signal.SIGINT)
                except OSError:
                    pass
        try:
            for _ in range(25):
                if not any(w.task is not None for w in workers):
                    break
                self._collect(workers, on_result, timeout=0.2)
        except KeyboardInterrupt:  # a third: leave now
            pass


def _send(w: _Worker, msg) -> bool:
    try:
        w.conn.send(msg)
        return True
    except (BrokenPipeError, OSError):
        return False
