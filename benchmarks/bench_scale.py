"""Issue 12's figures in one run: memory against run length, the compiled loop's real-time
factor end to end, and sweep throughput.

    .venv/bin/python benchmarks/bench_scale.py [--repeats 3] [--no-python] [--no-sweep]
                                               [--memory 600,6000]

1. Peak RSS (``ru_maxrss`` of a child ``smaexp run``, as ``bench_memory.py``) of the PI sine
   and of the adaptive inverse KP (K = 19: its close also merges 191 weight columns) for each
   ``--memory`` duration and the ratio of the longest to the shortest (target <= 1.3).
2. Real-time factor end to end: ``smaexp run SPEC --set duration=D`` in a child process for
   D = 61 and 601 s, ``--repeats`` times each; the factor is 540 s over the difference of the
   median wall times, so start-up (imports, numba's cache, the build) cancels and everything
   else counts: the loop, the Parquet files (parts and the streamed dataset, written by a
   worker thread beside the compiled loop), the close and its metrics. For the PI sine
   (``experiments/thesis/sine_pi.yaml``, target >= 1000x) and the adaptive inverse KP
   (``sine_kp.yaml``, K = 19, and the thesis's own settings on the thesis rig,
   ``thesis-rig/sine_kp_thesis.yaml``, K = 10; target >= 300x), with the compiled executor and
   with the Python one
   (``--set outputs.executor=...``). The same difference of the children's CPU time (user +
   system) is printed beside it (on a loaded machine it stretches less than wall time), and
   the loop's own factor (meta.json ``loop.real_time_factor``, median of the 601 s runs).
3. Sweep runs per minute with ``-j 1`` and ``-j 2`` (``bench_sweep.measure``, local pool).

Medians of the repeats; the load average is printed before and after (on a shared machine the
figures are lower bounds of what a quiet one gives).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
THESIS = ROOT / "experiments" / "thesis"
SHORT, LONG = 61.0, 601.0
#: (label, spec, target): the PI sine, the adaptive inverse KP of the Flexinol suite (K = 19,
#: wire history, gamma 30) and the thesis's own adaptive KP controller on the thesis rig (K = 10,
#: gamma 10: Ch. VI-B's settings)
RUNS = [("sine_pi", THESIS / "sine_pi.yaml", 1000.0),
        ("sine_kp", THESIS / "sine_kp.yaml", 300.0),
        ("kp_thesis", ROOT / "experiments" / "thesis-rig" / "sine_kp_thesis.yaml", 300.0)]


def _load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f} on {os.cpu_count()} cores"


def _last_meta(data: Path) -> dict:
    runs = sorted((data / "runs").iterdir(), key=lambda p: p.stat().st_mtime)
    return json.loads((runs[-1] / "meta.json").read_text())


def child_run(spec: Path, duration: float, data: Path, *sets: str) -> tuple[float, float, float, dict]:
    """(wall s, CPU s, peak RSS MiB, its meta.json) of one ``smaexp run`` in a child process."""
    cmd = [sys.executable, "-m", "smaexp", "run", str(spec), "--set", f"duration={duration:g}",
           "--data", str(data), "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(cmd)} failed")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0, _last_meta(data)


def real_time_factor(spec: Path, executor: str, repeats: int, data: Path) -> dict:
    """Median wall and CPU of the 61 s and 601 s runs and the factor of their difference."""
    child_run(spec, 1.0, data, f"outputs.executor={executor}")  # warm the caches
    runs: dict[float, list] = {SHORT: [], LONG: []}
    for _ in range(repeats):  # interleaved: a burst of load on a shared machine hits both
        for d in (SHORT, LONG):
            runs[d].append(child_run(spec, d, data, f"outputs.executor={executor}"))
    med = {d: (statistics.median(r[0] for r in rs), statistics.median(r[1] for r in rs))
           for d, rs in runs.items()}
    loop = statistics.median(r[3]["loop"]["real_time_factor"] for r in runs[LONG])
    ran = {r[3]["executor"] for rs in runs.values() for r in rs}
    dw = med[LONG][0] - med[SHORT][0]
    dc = med[LONG][1] - med[SHORT][1]
    span = LONG - SHORT
    return {"short": med[SHORT], "long": med[LONG], "wall_x": span / dw if dw > 0 else float("inf"),
            "cpu_x": span / dc if dc > 0 else float("inf"), "loop_x": loop, "ran": ",".join(sorted(ran))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--memory", default="600,6000", help="run lengths (s) for peak RSS; '' skips")
    ap.add_argument("--no-python", action="store_true", help="skip the Python executor's factors")
    ap.add_argument("--no-sweep", action="store_true")
    args = ap.parse_args()
    print(f"bench_scale: {_load()}")
    with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp:
        data = Path(tmp)
        durations = [float(d) for d in args.memory.split(",") if d]
        if durations:
            print("\n1. peak RSS of `smaexp run SPEC` (compiled executor)")
            for name, spec, _ in RUNS[:2]:  # the PI sine, and the KP run whose close merges 191 weight columns
                peaks = {}
                for d in durations:
                    wall, cpu, peak, _ = child_run(spec, d, data)
                    peaks[d] = peak
                    print(f"   {name:<9} {d:>8g} s   peak {peak:7.1f} MiB   wall {wall:6.2f} s")
                lo, hi = min(durations), max(durations)
                print(f"   {name:<9} ratio {hi:g} s / {lo:g} s: {peaks[hi] / peaks[lo]:.3f}  (target <= 1.3)")

        print(f"\n2. real-time factor end to end: 540 s / (median {LONG:g} s run - median {SHORT:g} s run), "
              f"{args.repeats} repeats")
        print(f"   {'spec':<9} {'executor':<9} {'61 s wall':>9} {'601 s wall':>10} {'factor':>8} "
              f"{'cpu factor':>10} {'loop only':>9}  target")
        for name, spec, goal in RUNS:
            for executor in ("compiled",) + (() if args.no_python else ("python",)):
                f = real_time_factor(spec, executor, args.repeats, data)
                target = f">= {goal:g}x" if executor == "compiled" else ""
                if f["ran"] != executor:
                    raise SystemExit(f"{name}: asked for {executor}, ran {f['ran']}")
                print(f"   {name:<9} {executor:<9} {f['short'][0]:8.2f}s {f['long'][0]:9.2f}s "
                      f"{f['wall_x']:7.0f}x {f['cpu_x']:9.0f}x {f['loop_x']:8.0f}x  {target}", flush=True)

    if not args.no_sweep:
        import bench_sweep

        print("\n3. sweep throughput (bench_sweep.measure: 8 points of 20 s, local pool)")
        fig = bench_sweep.measure(points=8, duration=20.0, repeats=args.repeats, dask=False)
        for backend, rate, loop in fig["rows"]:
            print(f"   {backend:<12} {rate:6.1f} runs/min   (one run's loop {loop:.2f} s)")
    print(f"\nbench_scale: {_load()}")


if __name__ == "__main__":
    main()
