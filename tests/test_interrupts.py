"""Ctrl-C, SIGTERM and SIGKILL on a real `smaexp run` process: nothing recorded is lost."""

import json
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from smaexp.store import catalog as store
from tests.conftest import REPO, SMALL_SPEC
from tests.helpers import record_times, wait_for_parts

FLUSH_S = 0.5
PACE = 20.0  # simulated seconds per wall second: a 300 s spec takes 15 s unless stopped


def _start(tmp_path, data_root, python=("-m", "smaexp"), n_parts=1):
    """``smaexp run`` of a long paced spec in a child process, once ``n_parts`` parts are on disk."""
    spec = tmp_path / "long.yaml"
    spec.write_text(SMALL_SPEC.replace("duration: 2.0", "duration: 300.0").replace("dt: 0.002", "dt: 0.001")
                    + f"outputs: {{pace: {PACE}, flush_interval_s: {FLUSH_S}}}\n")
    proc = subprocess.Popen([sys.executable, *python, "run", str(spec), "--data", str(data_root), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    try:
        return proc, wait_for_parts(data_root, proc, n_parts)[0]
    except BaseException:
        proc.kill()
        proc.communicate()
        raise


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_aborts_cleanly_and_keeps_every_row(tmp_path, data_root, sig):
    proc, run_dir = _start(tmp_path, data_root)
    time.sleep(random.Random(sig.value).uniform(0.0, 1.0))  # somewhere in a block (seeded)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)  # (a hang guard only: the run alone is 15 s)
    assert "Traceback" not in err
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["status"] == "aborted"
    assert sig.name in meta["reason"] and meta["interrupt"] == sig.name
    df = store.load_signals(run_dir)  # compacted, readable
    assert (run_dir / "signals.parquet").exists() and not (run_dir / "signals.parts").exists()
    n = len(df)
    assert n == meta["n_samples"] == meta["loop"]["steps"]  # every step taken is recorded
    assert np.allclose(df["t"].to_numpy(), np.arange(n) * 0.001)
    # the run stopped long before its end, and the pace held it back: simulated time is never
    # ahead of the loop's wall time * pace (a loaded machine may only fall behind it)
    assert n < 300_000
    assert df["t"].iloc[-1] <= meta["loop"]["wall_s"] * PACE + 0.05
    assert df["voltage"].notna().all()
    assert df["voltage"].iloc[-1] == 0.0  # the step the signal landed on commands 0 V
    assert proc.returncode == 128 + sig.value


def test_sigkill_leaves_readable_parts_and_incomplete_listing(tmp_path, data_root):
    proc, run_dir = _start(tmp_path, data_root, n_parts=3)  # two flush intervals seen
    time.sleep(FLUSH_S)
    killed_after = time.time()
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["status"] == "running"  # nobody could update it...
    rows = {r["run_id"]: r for r in store.list_runs(data_root)}
    assert rows[meta["run_id"]]["status"] == "incomplete"  # ...but the listing knows
    df = store.load_signals(run_dir)  # every part is a complete file
    assert len(df) > 0
    assert np.allclose(np.diff(df["t"].to_numpy()), 0.001)
    # the record (a simulation's: the streamed dataset's row groups, listed in its log) is
    # written every flush interval of wall time while the run goes on, so the kill loses at
    # most about one interval: the bound is the interval plus the slowest interval between two
    # pieces measured on this machine in this run (a loaded machine only widens both), so a
    # writer that stopped flushing after its first pieces fails it
    writes = record_times(run_dir)
    assert len(writes) >= 3
    assert sorted(p.suffix for p in (run_dir / "signals.parts").iterdir()) == [".log", ".stream"]
    slowest = max(np.diff(writes))
    assert killed_after - writes[-1] <= FLUSH_S + slowest + 0.25
    # repair: the parts merge into signals.parquet with the same rows; the run is closed as
    # aborted, with a note saying why and its metrics over the recovered rows
    from smaexp.cli import main
    assert main(["runs", "--data", str(data_root), "--repair"]) == 0
    assert (run_dir / "signals.parquet").exists() and not (run_dir / "signals.parts").exists()
    assert store.load_signals(run_dir).equals(df)
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["status"] == "aborted" and meta["n_samples"] == len(df)
    assert "repaired" in meta["reason"] and f"{len(df)} samples recovered" in meta["reason"]
    assert store.list_runs(data_root)[0]["status"] == "aborted"
    import pyarrow.parquet as pq
    assert pq.read_schema(run_dir / "signals.parquet").metadata[b"smaexp.status"] == b"aborted"
    # the metrics are those of the recovered rows (oracle: numpy on the merged columns)
    t, r, y = (df[c].to_numpy() for c in ("t", "reference", "displacement"))
    w = meta["metrics"]["window"]
    m = t >= t[0] + w["skip_s"]
    if m.any():
        assert meta["metrics"]["rms_error"] == pytest.approx(np.sqrt(np.mean((r[m] - y[m]) ** 2)), rel=1e-12)
    e = r - y
    assert meta["metrics"]["whole_run"]["rms_error"] == pytest.approx(np.sqrt(np.mean(e * e)), rel=1e-12)


# the child's own `smaexp run`, with the run's cleanup (the compaction of the parts) made the
# moment of a second Ctrl-C: the first one ends the loop, the second lands in the cleanup
_SECOND_IN_CLEANUP = ("-c", """
import os, signal, sys
from smaexp.cli import main
from smaexp.run import session
close = session._close
def _close(*args, **kw):
    os.kill(os.getpid(), signal.SIGINT)  # the second Ctrl-C, while cleaning up
    return close(*args, **kw)
session._close = _close
sys.exit(main(sys.argv[1:]))
""")


# two Ctrl-C the moment the loop has ended, as the compiled loop's writer thread still writes
_TWO_AFTER_THE_LOOP = ("-c", """
import os, signal, sys
from smaexp.cli import main
from smaexp.loop import realtime
finish = realtime.OffloadedSink.finish
def _finish(self, result):
    os.kill(os.getpid(), signal.SIGINT)
    os.kill(os.getpid(), signal.SIGINT)
    return finish(self, result)
realtime.OffloadedSink.finish = _finish
sys.exit(main(sys.argv[1:]))
""")


# ... and two Ctrl-C while the run's thread waits for that writer (Thread.join in finish), the
# writer made slow: a join interrupted by a signal leaves CPython 3.11's thread marked stopped
# while it still writes, so the cleanup must not take that for the writer's end
_TWO_IN_THE_WRITERS_JOIN = ("-c", """
import os, signal, sys, threading, time
from smaexp.cli import main
from smaexp.loop import realtime
from smaexp.store import dataset
write = dataset.ParquetSink.write
def _write(self, block):
    time.sleep(0.05)
    return write(self, block)
dataset.ParquetSink.write = _write
finish = realtime.OffloadedSink.finish
main_thread = threading.main_thread().ident
def _finish(self, result):
    def twice():  # to the main thread, blocked in the join: it wakes for them
        signal.pthread_kill(main_thread, signal.SIGINT)
        time.sleep(0.01)
        signal.pthread_kill(main_thread, signal.SIGINT)
    threading.Timer(0.03, twice).start()
    return finish(self, result)
realtime.OffloadedSink.finish = _finish
sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.parametrize("child,seconds", [(_TWO_AFTER_THE_LOOP, 20), (_TWO_IN_THE_WRITERS_JOIN, 100)],
                         ids=["after-the-loop", "in-the-writers-join"])
def test_two_ctrl_c_after_the_loop_keep_every_row_in_the_parts_and_count_them(tmp_path, data_root,
                                                                                  child, seconds):
    # formerly: a traceback (the completed loop's reason is None), the meta left `running`, and
    # the rows the writer thread still had were not counted (nor, later, the unfinished part's)
    spec = REPO / "experiments" / "thesis" / "sine_pi.yaml"
    out = subprocess.run([sys.executable, *child, "run", str(spec), "--set", f"duration={seconds}",
                          "--set", "outputs.executor=compiled", "--data", str(data_root), "--quiet"],
                         capture_output=True, text=True, cwd=REPO, timeout=600)
    assert "Traceback" not in out.stderr and out.returncode == 130, out.stderr
    run_dir, = (data_root / "runs").iterdir()
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["status"] == "aborted" and meta["executor"] == "compiled"
    assert meta["reason"] == "interrupted by SIGINT; cleanup skipped by a second signal"
    assert (run_dir / "signals.parts").is_dir() and not (run_dir / "signals.parquet").exists()
    assert not [p.name for p in (run_dir / "signals.parts").iterdir() if p.name.startswith(".")]
    df = store.load_signals(run_dir)
    n = seconds * 1000
    assert len(df) == meta["n_samples"] == n  # every step the loop took
    assert np.allclose(df["t"].to_numpy(), np.arange(n) * 0.001)


def test_second_ctrl_c_skips_cleanup_but_dataset_stays_readable(tmp_path, data_root):
    proc, run_dir = _start(tmp_path, data_root, python=_SECOND_IN_CLEANUP)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert "Traceback" not in err
    assert proc.returncode == 130
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["status"] == "aborted" and meta["interrupt"] == "SIGINT"
    assert meta["reason"] == "interrupted by SIGINT; cleanup skipped by a second signal"
    # the cleanup was skipped: the parts are not merged, and what they hold is readable
    assert (run_dir / "signals.parts").is_dir() and not (run_dir / "signals.parquet").exists()
    df = store.load_signals(run_dir)
    assert len(df) == meta["n_samples"] > 0 and np.allclose(np.diff(df["t"].to_numpy()), 0.001)
    # repair merges them later, with the same rows; the status stays
    from smaexp.cli import main
    assert main(["runs", "--data", str(data_root), "--repair"]) == 0
    assert (run_dir / "signals.parquet").exists() and not (run_dir / "signals.parts").exists()
    assert store.load_signals(run_dir).equals(df)
    assert json.loads((run_dir / "meta.json").read_text())["status"] == "aborted"
