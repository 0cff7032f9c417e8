"""What runs one grid point, in a local pool process (:func:`local_worker_main`) or on a Dask
worker (:mod:`smaexp.sweep.remote`): :func:`smaexp.run.session.execute` on the point's
validated spec, then the point's table row.

A point never raises: a run that fails is a ``failed`` run in the store (the session records
it), an error before the run folder exists (the data folder, say) is a row with status
``error``, and a stop that lands before the run started is a row with status ``not run``.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any, Callable

from ..compiled.planning import runs_many
from ..compiled.warmup import cache_ready
from ..errors import SmaexpError
from ..loop.runner import StopFlag
from ..run.session import execute
from ..spec import LoadedSpec
from .metrics import run_row


def not_run_row(status: str, reason: str) -> dict[str, Any]:
    return {"run_id": None, "status": status, "reason": reason}


def run_point(loaded: LoadedSpec, data_root: str | os.PathLike, skip_s: float | None,
              stop: StopFlag, on_block: Callable[[int, int], None] | None = None) -> tuple[dict, Path | None]:
    """Run one point into ``data_root``; returns ``(row, run_dir)`` (``run_dir`` None when no
    run folder was made). ``stop``: set it to end the run as a signal would. The process is a
    worker that runs many points: short points take the compiled loop too, loaded once per
    worker (:func:`smaexp.compiled.planning.runs_many`)."""
    runs_many(cache_ready)
    try:
        # on_block also while the run waits for numba's first compilation: a stop lands there
        out = execute(loaded, data_root, on_block=on_block, stop=stop,
                      on_wait=None if on_block is None else (lambda: on_block(0, 0)))
    except KeyboardInterrupt:
        return not_run_row("not run", "the sweep was stopped before this run started"), None
    except SmaexpError as err:
        return not_run_row("error", str(err)), None
    except Exception as exc:  # noqa: BLE001 - a bug must not stop the other points
        return not_run_row("error", f"{type(exc).__name__}: {exc}"), None
    row = run_row(out.run_dir, out.meta, skip_s)
    row["source"] = "ran"
    return row, out.run_dir


class PipeStopper:
    """``on_block`` of a local worker's run: a message from the sweep (or its end of the pipe
    closing: the sweep process died) stops the run, once, as the sweep's signal would."""

    def __init__(self, conn, flag: StopFlag):
        self.conn = conn
        self.flag = flag
        self.exit_after = False

    def __call__(self, k: int, n: int) -> None:
        if self.flag.signal is not None or not self.conn.poll():
            return
        try:
            msg = self.conn.recv()
        except (EOFError, OSError):
            msg, self.exit_after = ("stop", "SIGHUP"), True
        if msg is None:
            msg, self.exit_after = ("stop", "SIGTERM"), True
        if self.flag.signal is None:
            self.flag.set(msg[1])


def local_worker_main(conn, data_root: str, skip_s: float | None) -> None:
    """A local pool process: take ``("run", index, loaded)`` from ``conn``, answer
    ``("done", index, row)``; ``None`` or a closed pipe ends it.

    The process leaves the terminal's process group, so a Ctrl-C reaches only the sweep, which
    stops the runs in flight exactly once each (a second signal to a run skips its cleanup, as
    for ``smaexp run``). While idle it ignores SIGINT; during a run the session's handlers apply.
    """
    if hasattr(os, "setpgrp"):
        os.setpgrp()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        if msg[0] != "run":  # a stop that came after this worker's run had ended
            continue
        _, index, loaded = msg
        stopper = PipeStopper(conn, StopFlag())
        try:
            row, _ = run_point(loaded, data_root, skip_s, stopper.flag, on_block=stopper)
        except BaseException as exc:  # noqa: BLE001 - e.g. KeyboardInterrupt from a direct kill -INT
            row = not_run_row("error", f"{type(exc).__name__}: {exc}")
        try:
            conn.send(("done", index, row))
        except (BrokenPipeError, OSError):
            return
        if stopper.exit_after:
            return
