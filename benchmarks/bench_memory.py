"""Peak memory of `smaexp run` against run length (issue 12.1: memory flat in run length).

    python benchmarks/bench_memory.py [--spec SPEC] [--durations 600,6000] [--day] [--keep DIR]
    python benchmarks/bench_memory.py --replay RUN --replay-data DATA [--durations 600,6000]

Runs ``smaexp run SPEC --set duration=D`` in a child process for each duration and prints its
peak resident set size (``ru_maxrss`` of that child, from ``os.wait4``) and wall time, then the
ratio of the longest run's peak to the shortest's (target <= 1.3 for 6000 s against 600 s).
Then it starts a 100000 s run and a 60 s run and prints how long each took to start (the first
part file on disk: imports, the build and its checks, the first second of the loop), and
stops them with SIGINT: a long run must start as promptly as a short one.

``--replay RUN --replay-data DATA`` measures replays instead: ``--durations`` seconds of the
stored run ``RUN`` (a 1 kHz dataset, e.g. a long sine_pi run) replayed with ``resample: exact``
and an open-loop drive; the replay reads the run a row group at a time.

``--day`` adds a 24 h run at 1 kHz (``duration=86400``, 86.4 M steps: at ~4.5 us a step, 7-10
minutes of CPU, about 7 GB of dataset, twice that on disk while the parts are merged); run it
under ``nice`` on a shared machine. Data go to a temporary folder, removed at the end, unless
``--keep DIR`` is given.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "experiments" / "thesis" / "sine_pi.yaml"
START_DURATION = 100000


REPLAY_SPEC = """\
name: replay-bench
duration: 10
dt: 0.001
reference: {{kind: constant, value: 0.0}}
plant: {{kind: replay, run: {run}, data: {data}, resample: exact}}
controller: {{kind: open_loop_voltage}}
safety: {{stuck_s: null}}
"""


def _cmd(spec: Path, duration: float, data: Path) -> list[str]:
    return [sys.executable, "-m", "smaexp", "run", str(spec), "--set", f"duration={duration:g}",
            "--data", str(data), "--quiet"]


def measure(spec: Path, duration: float, data: Path) -> tuple[float, float, int]:
    """(peak RSS in MiB, wall s, exit code) of one run in a child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(_cmd(spec, duration, data), cwd=ROOT, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return usage.ru_maxrss / 1024.0, time.perf_counter() - t0, proc.returncode


def time_to_start(spec: Path, duration: float, data: Path, timeout_s: float = 60.0) -> tuple[float | None, float | None]:
    """``(started, ended)``: seconds from launch until the run's first part file exists (None
    if not within ``timeout_s``, or if the run ended first), and until the run ended, when it
    ended before a part was seen (a short run can finish and remove its parts between two
    looks). The run is then stopped with SIGINT (it ends aborted, its rows kept)."""
    before = set((data / "runs").glob("*")) if (data / "runs").is_dir() else set()
    t0 = time.perf_counter()
    proc = subprocess.Popen(_cmd(spec, duration, data), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    started = None
    try:
        while time.perf_counter() - t0 < timeout_s and proc.poll() is None:
            new = set((data / "runs").glob("*")) - before if (data / "runs").is_dir() else set()
            if any(any((d / "signals.parts").glob("part-*.parquet")) for d in new):
                started = time.perf_counter() - t0
                break
            time.sleep(0.02)
        ended = time.perf_counter() - t0 if started is None and proc.poll() is not None else None
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return started, ended


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", type=Path, default=SPEC)
    ap.add_argument("--durations", default="600,6000", help="comma-separated run lengths, s")
    ap.add_argument("--day", action="store_true", help="also a 24 h run (duration=86400)")
    ap.add_argument("--no-start", action="store_true", help="skip the 100000 s start-up check")
    ap.add_argument("--keep", type=Path, default=None, help="data folder to keep (default: temporary)")
    ap.add_argument("--replay", default=None, help="replay this stored run instead (id or folder)")
    ap.add_argument("--replay-data", type=Path, default=Path("data"), help="data root of --replay")
    args = ap.parse_args()
    durations = [float(d) for d in args.durations.split(",") if d]
    if args.day:
        durations.append(86400.0)
    tmp = None
    if args.keep is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench-memory-")
        data = Path(tmp.name)
    else:
        data = args.keep
    try:
        if args.replay is not None:
            data.mkdir(parents=True, exist_ok=True)
            args.spec = data / "replay-bench.yaml"
            args.spec.write_text(REPLAY_SPEC.format(run=args.replay, data=args.replay_data.resolve()))
            args.no_start = True
        load = os.getloadavg()
        print(f"spec      {args.spec.name}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
              f"on {os.cpu_count()} cores")
        peaks = {}
        for d in durations:
            peak, wall, code = measure(args.spec, d, data)
            peaks[d] = peak
            print(f"run       duration {d:>8g} s: peak RSS {peak:8.1f} MiB, wall {wall:8.1f} s"
                  f"{'' if code == 0 else f'  (exit code {code})'}", flush=True)
        if len(peaks) >= 2:
            lo, hi = min(durations[:2]), max(durations[:2])
            ratio = peaks[hi] / peaks[lo]
            print(f"ratio     peak({hi:g} s) / peak({lo:g} s) = {ratio:.3f}   [target <= 1.3]")
        if 86400.0 in peaks and len(durations) > 1:
            print(f"ratio     peak(86400 s) / peak({min(durations):g} s) = "
                  f"{peaks[86400.0] / peaks[min(durations)]:.3f}")
        if not args.no_start:
            for d in (START_DURATION, 60):
                s, ended = time_to_start(args.spec, d, data)
                print(f"start     duration {d:>8g} s: "
                      + (f"first part on disk after {s:.2f} s" if s is not None
                         else f"ended after {ended:.2f} s, before a part was seen" if ended is not None
                         else "no part on disk after 60 s (did not start)"), flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()


if __name__ == "__main__":
    main()
