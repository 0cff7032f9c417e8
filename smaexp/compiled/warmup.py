"""The compiled loop's first compilation, taken out of the runs' way.

Numba compiles the compiled loop (:mod:`smaexp.compiled._loop_block`) once per install (about a
minute of one core on a 2-core machine) and keeps it in its on-disk cache; later processes load
it in a few tenths of a second. Which executor a run gets depends on the run alone
(:func:`smaexp.compiled.planning.plan`), never on the cache; what the cache decides is who pays the
compilation (:func:`prepare`, before the run's folder exists):

* a run that takes the compiled loop on a cold cache waits for a warm-up process to compile it
  (started here unless one runs), then loads it: the compilation's memory (LLVM's, some
  150 MB) is not in the run's peak, and two runs started together compile once;
* a covered run that is too short for the compiled loop (the README's first command) takes the
  Python loop and leaves a warm-up compiling in the background for the runs after it.

``SMAEXP_WARMUP=0`` turns this off: a compiled run on a cold cache then compiles in its own
process, as numba does by itself (the test suite does so: its runs must not depend on what ran
before them).

The warm-up holds an exclusive ``flock`` on ``smaexp-loop-warmup.lock`` in numba's cache
folder while it compiles (a second warm-up waits for it, then finds the cache warm; the lock
goes with the process, whatever ends it) and writes its pid and start time into the file. It
is started through a short-lived intermediate process, so it is nobody's child (no run reaps
it, and a run's resource usage, peak memory included, never counts it).

    python -m smaexp.run.warmup             # compile now, in the foreground
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["enabled", "cache_ready", "running_since", "start", "prepare", "wait", "compile_loop", "COMPILE_S"]

#: about what the first compilation costs (45-50 s measured on a 2-core machine); a run waits
#: at most four times this for a warm-up before it compiles the loop itself
COMPILE_S = 60.0
LOCK_NAME = "smaexp-loop-warmup.lock"
LOG_NAME = "smaexp-loop-warmup.log"


def enabled() -> bool:
    """Whether a cold cache starts a background warm-up (``SMAEXP_WARMUP`` is not ``0``)."""
    return os.environ.get("SMAEXP_WARMUP", "1").strip().lower() not in ("0", "false", "no", "off")


def _run_steps():
    from . import executor as compiled  # noqa: F401  (its check_cache flushes a stale cache first)
    from ._loop_block import run_steps
    return run_steps


def cache_folder() -> Path | None:
    """Numba's cache folder of the compiled loop (None: numba has none, say read-only)."""
    try:
        return Path(_run_steps()._cache.cache_path)
    except (AttributeError, OSError):
        return None


def cache_ready() -> bool | None:
    """Whether numba's on-disk cache holds the compiled loop for this machine's code generator
    (the index numba itself reads: stale entries of changed sources are dropped by numba;
    :func:`smaexp.compiled.executor.check_cache` flushes those of changed callees). None when numba's
    cache cannot be read this way (another numba version, say): the caller then behaves as if
    there were no warm-up."""
    try:
        disp = _run_steps()
        if disp.signatures:  # compiled or loaded in this process already
            ready = True
        else:
            index = disp._cache._cache_file._load_index()
            magic = disp.targetctx.codegen().magic_tuple()
            ready = any(key[1] == magic for key in index)
    except Exception:  # noqa: BLE001 (numba internals: any surprise means "cannot tell")
        return None
    if ready:
        _write_stamp()
    return ready


#: the sources numba's cache of the loop depends on (relative to the package; ``compiled/_loop_*``
#: are globbed: every module of the loop)
_LOOP_SOURCES = ("models/_kernels.py", "models/_kp_columns.py", "plants/_wire_kernel.py")
STAMP_PREFIX = "smaexp-loop-ready-"


def stamp_path() -> Path | None:
    """The note a process leaves once it has found the compiled loop in numba's cache, found
    without importing numba (half a second of CPU, most of a short run's start-up): its name
    is a hash of what the cache's validity depends on (the loop's sources, numba's install,
    Python's version and binary, ``NUMBA_CACHE_DIR``), and it lies where numba keeps the cache
    (``NUMBA_CACHE_DIR``, else the package's ``__pycache__``). None: it cannot be placed."""
    import hashlib
    import importlib.util

    try:
        found = importlib.util.find_spec("numba")
        if found is None or found.origin is None:
            return None
        pkg = Path(__file__).resolve().parents[1]
        # the interpreter itself, not the name it was started by: `smaexp` (a script whose
        # first line names python3) and `python -m smaexp` are one interpreter, one cache, and
        # a stamp per name made each switch cost a short run numba's import (0.3 s)
        parts = [sys.version, os.path.realpath(sys.executable), os.environ.get("NUMBA_CACHE_DIR", "")]
        loop = sorted((pkg / "compiled").glob("_loop_*.py"))
        for p in loop + [pkg / s for s in _LOOP_SOURCES] + [Path(found.origin)]:
            st = p.stat()
            parts.append(f"{p}:{st.st_size}:{st.st_mtime_ns}")
    except (OSError, ImportError, ValueError):
        return None
    key = hashlib.sha1("\n".join(parts).encode()).hexdigest()[:16]
    env = os.environ.get("NUMBA_CACHE_DIR", "").strip()
    base = Path(env) if env else Path(__file__).resolve().parent / "__pycache__"
    return base / f"{STAMP_PREFIX}{key}"


def stamped() -> bool:
    """Whether a process has found the compiled loop in numba's cache since the loop's sources,
    numba or Python last changed (:func:`stamp_path`). Used where a run only needs to know
    whether to start a warm-up (a short run on the Python loop): a false yes (numba's cache
    emptied by hand) means no background warm-up; the run that takes the compiled loop still
    asks numba (:func:`cache_ready`)."""
    path = stamp_path()
    return path is not None and path.exists()


def _write_stamp() -> None:
    path = stamp_path()
    if path is None or path.exists():
        return
    try:
        for old in path.parent.glob(f"{STAMP_PREFIX}*"):  # of older sources
            old.unlink(missing_ok=True)
        path.touch()
    except OSError:
        pass


def _lock_path() -> Path | None:
    folder = cache_folder()
    return None if folder is None else folder / LOCK_NAME


def running_since() -> float | None:
    """Seconds since the running warm-up started, or None when none runs."""
    path = _lock_path()
    if path is None or not path.exists():
        return None
    try:
        with open(path, "r+") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:  # held: a warm-up compiles
                fields = f.read().split()
                try:
                    return max(0.0, time.time() - float(fields[1]))
                except (IndexError, ValueError):
                    return 0.0
            fcntl.flock(f, fcntl.LOCK_UN)
            return None
    except OSError:
        return None


def start() -> bool:
    """Start a warm-up in the background unless one runs; True when one runs now."""
    return _spawn() is not None


def _spawn() -> int | None:
    """The pid of the running warm-up (0: one runs, started elsewhere), of a new one, or None
    (none could be started: no cache folder, no process). The new one is started by an
    intermediate process (``--detach``) that exits at once: the warm-up is reparented away from
    the caller, in its own session, with no terminal; its output goes to ``smaexp-loop-warmup.log``
    beside the lock."""
    if running_since() is not None:
        return 0
    if cache_folder() is None:
        return None
    env = dict(os.environ, SMAEXP_WARMUP="0", SMAEXP_EXECUTOR="compiled")
    try:
        out = subprocess.run([sys.executable, "-m", "smaexp.compiled.warmup", "--detach"], env=env,
                             stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60)
        return int(out.stdout.split()[-1]) if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError, ValueError, IndexError):
        return None


def _detach() -> int:
    """(The intermediate process.) Start the warm-up and print its pid."""
    folder = cache_folder()
    if folder is None:
        return 1
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / LOG_NAME, "ab") as log:
        proc = subprocess.Popen([sys.executable, "-m", "smaexp.compiled.warmup"], stdin=subprocess.DEVNULL,
                                stdout=log, stderr=log, start_new_session=True, close_fds=True)
    print(proc.pid, flush=True)
    return 0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # someone else's process: it exists
        return True
    return True


def prepare(plan, *, say=None, cancelled=None) -> str | None:
    """Before a run whose executor is ``plan`` (:func:`smaexp.compiled.planning.plan`): make numba's
    cache hold the compiled loop when the run takes it (waiting for a warm-up), or start one in
    the background when the run is covered but too short for it; see the module docstring.
    ``say``: called with a line for the user before a wait; ``cancelled``: polled while it
    waits, True ends the wait (a signal asked the run to stop: the caller ends it before it
    starts). Returns a note for the run's ``meta.json``, or None: nothing to say (a warm cache,
    an uncovered run, ``SMAEXP_WARMUP=0``, a cache this cannot read, or a cancelled wait)."""
    name = plan.name
    if name == "python" and not plan.short:
        return None
    if not enabled() or (name == "python" and stamped()) or cache_ready() is not False:
        return None
    if name == "python":
        if not start():
            return None
        note = ("compiling the compiled loop in the background for later, longer runs (numba, once "
                "per install, about a minute of one core); this run is short and takes the Python loop")
        if say is not None:
            say(note)
        return note
    if say is not None:
        say("compiling the compiled loop (numba, once per install, about a minute); later runs "
            "load it in a fraction of a second")
    cancelled = cancelled or (lambda: False)
    t0 = time.monotonic()
    pid = _spawn()
    if pid:  # a new warm-up: until it holds the lock (its imports), or ends
        while (running_since() is None and _alive(pid) and time.monotonic() - t0 < 60.0
               and not cancelled()):
            time.sleep(0.05)
    if pid is not None:
        wait(4.0 * COMPILE_S, cancelled=cancelled)
    if cancelled():
        return None
    if cache_ready():
        return f"waited {time.monotonic() - t0:.0f} s for the compiled loop's first compilation (once per install)"
    return (f"the background compilation did not finish (see {LOG_NAME} in numba's cache folder): "
            "this run compiled the loop itself")


def wait(timeout_s: float, poll_s: float = 0.1, cancelled=None) -> bool:
    """Wait up to ``timeout_s`` for a running warm-up to end (or until ``cancelled()``); True
    when none runs any more."""
    deadline = time.monotonic() + timeout_s
    while running_since() is not None:
        if time.monotonic() >= deadline or (cancelled is not None and cancelled()):
            return False
        time.sleep(poll_s)
    return True


_WARM_SPECS = (
    "controller: {kind: pid_displacement, kp: 1.0, ki: 0.5}",
    "controller: {kind: inverse_kp}",
    "controller: {kind: inverse_glomap}",
    "controller: {kind: inverse_kp_pi, anticipate: true}",
    "controller: {kind: inverse_oracle}",
    "controller: {kind: bound_fastest_cooling}",
)


def compile_loop() -> None:
    """Compile the loop (and the models' kernels its build uses) by taking a few compiled steps
    of a run of every compiled controller kind in memory (PID, inverse KP, GLO-MAP, KP + PI,
    the oracle, the bound): the loop itself has one signature for every controller, so the
    first run compiles it and the others load the rest (and check that each packs)."""
    from ..build import build
    from ..spec import loads_spec
    from .executor import CompiledSteps
    from ..loop.runner import StopFlag, run_loop

    class _Null:
        def write(self, block):
            pass

    base = ("name: warmup\nduration: 0.02\ndt: 0.001\nseed: 1\n"
            "reference: {kind: sine, offset: 8.0, amplitude: 4.0, frequency_hz: 0.05}\n")
    with tempfile.TemporaryDirectory() as tmp:
        for ctrl in _WARM_SPECS:
            plant = "" if "plant:" in ctrl else "plant: {kind: simulated_wire}\n"
            loaded = loads_spec(base + plant + ctrl + "\n", filename=str(Path(tmp) / "warmup.yaml"))
            b = build(loaded)
            stop = StopFlag()
            ex = CompiledSteps(b.plant, b.controller, b.safety, stop, b.dt)
            ex.prefetch = False  # no helper thread (smaexp.loop.ahead): a forkserver loads this
            run_loop(reference=b.reference, n_steps=b.n_steps, dt=b.dt, plant=b.plant,
                     controller=b.controller, safety=b.safety, sinks=[_Null()], seed=1,
                     stop=stop, executor=ex, block_rows=1000)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--detach"]:
        return _detach()
    if argv:
        print("usage: python -m smaexp.run.warmup   (compiles the compiled loop into numba's cache)",
              file=sys.stderr)
        return 2
    path = _lock_path()
    if path is None:
        print("smaexp warm-up: numba has no cache folder here; nothing to do", file=sys.stderr)
        return 1
    try:
        os.nice(10)  # the runs that start meanwhile come first
    except OSError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as f:
        # another warm-up may compile (or a run look, for an instant): after it, the cache is
        # warm and this ends at once
        fcntl.flock(f, fcntl.LOCK_EX)
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()} {time.time():.3f}\n")
        f.flush()
        t0 = time.monotonic()
        if not cache_ready():
            compile_loop()
        print(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} pid {os.getpid()}: the compiled loop is in "
              f"numba's cache ({time.monotonic() - t0:.1f} s)", flush=True)
        f.seek(0)
        f.truncate()
    return 0


if __name__ == "__main__":
    sys.exit(main())
