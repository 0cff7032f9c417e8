"""End-to-end cost of ``--rerun save`` (issue target: a 1 kHz, 120 s run takes at most 10 %
longer with it than without).

    python benchmarks/bench_run_stream.py [--repeats 5] [--duration 120]

Runs ``smaexp run experiments/thesis/sine_pi.yaml --set duration=120 -q`` as a subprocess,
alternating without and with ``--rerun save`` (so drifting machine load hits both alike), and
prints the median wall time of each, the overhead in %, and the median loop-only time from each
run's meta.json ``loop.wall_s``, and the CPU time of all the command's processes (what
streaming adds there is paid in wall time whenever no core is idle). The machine is shared, so
single numbers are noisy: read the medians, and the spread printed beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SPEC = REPO / "experiments" / "thesis" / "sine_pi.yaml"
_SCRIPT = Path(sys.executable).with_name("smaexp")  # the console script, as a user runs it
SMAEXP = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "smaexp"]


def one_run(data: Path, duration: float, save: bool) -> tuple[float, float, float, Path]:
    """(wall s of the whole command, its CPU s (user + system, with its children),
    loop.wall_s from meta.json, run folder)."""
    before = set((data / "runs").iterdir()) if (data / "runs").exists() else set()
    cmd = [*SMAEXP, "run", str(SPEC), "--set", f"duration={duration:g}", "-q", "--data", str(data)]
    if save:
        cmd += ["--rerun", "save"]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=REPO)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    (run_dir,) = set((data / "runs").iterdir()) - before
    meta = json.loads((run_dir / "meta.json").read_text())
    problems = (meta.get("streaming") or {}).get("problems")
    if save and (problems or not (run_dir / "recording.rrd").exists()):
        raise SystemExit(f"streaming failed in {run_dir}: {problems}")
    return wall, cpu, meta["loop"]["wall_s"], run_dir


def spread(xs: list[float]) -> str:
    return f"[{min(xs):.2f} .. {max(xs):.2f}]"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=120.0)
    args = ap.parse_args()
    walls: dict[bool, list[float]] = {False: [], True: []}
    loops: dict[bool, list[float]] = {False: [], True: []}
    cpus: dict[bool, list[float]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        one_run(data, 2.0, True)  # warm caches (numba, file system) once, not timed
        for _ in range(args.repeats):
            for save in (False, True):
                wall, cpu, loop, run_dir = one_run(data, args.duration, save)
                walls[save].append(wall)
                cpus[save].append(cpu)
                loops[save].append(loop)
                if save:
                    rrd_mb = (run_dir / "recording.rrd").stat().st_size / 1e6
    med = statistics.median
    base, save = med(walls[False]), med(walls[True])
    print(f"smaexp run sine_pi.yaml --set duration={args.duration:g} -q, median of {args.repeats} "
          f"alternating subprocess runs ({os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.2f} at the end):")
    print(f"  without --rerun   wall {base:6.2f} s {spread(walls[False])}   "
          f"loop {med(loops[False]):5.3f} s {spread(loops[False])}")
    print(f"  --rerun save      wall {save:6.2f} s {spread(walls[True])}   "
          f"loop {med(loops[True]):5.3f} s {spread(loops[True])}   (recording {rrd_mb:.1f} MB)")
    print(f"  overhead          wall {100 * (save / base - 1):+6.1f} %   "
          f"loop {100 * (med(loops[True]) / med(loops[False]) - 1):+6.1f} %   (target: wall <= +10 %)")
    print(f"  CPU (all processes) without {med(cpus[False]):.2f} s, with {med(cpus[True]):.2f} s: "
          f"streaming adds {med(cpus[True]) - med(cpus[False]):+.2f} s of CPU, which is free in wall "
          "time only where a core is idle")
    pairs = [100 * (s / b - 1) for b, s in zip(walls[False], walls[True])]
    print(f"  per-pair wall overhead: {', '.join(f'{p:+.1f}' for p in pairs)} % "
          f"(median {med(pairs):+.1f} %)")


if __name__ == "__main__":
    main()
