"""Issue 20's figures in one run, as ratios to a plain C loop measured here, and issue 12's
memory against run length.

    .venv/bin/python benchmarks/bench_scale.py [--repeats 3] [--quick] [--no-python]
                                               [--no-sweep] [--memory 600,6000] [--only sine_pi,...]

0. The yardstick: ``benchmarks/c_loop/pi_sine.c`` (the PI sine's work per step: reference, two
   noisy sensors, PID, safety checks, heat balance, cosine kinetics with a reversal stack,
   eleven float64 columns), built with the system's C compiler and measured as smaexp is
   (:func:`c_loop.measure`). Without a compiler the ratios are left out.
1. Real-time factor end to end: ``smaexp run SPEC --set duration=D`` in a child process for
   D = 61 and 601 s, run interleaved ``--repeats`` times; each pair's factor is 540 s over
   its wall difference, so start-up (imports, numba's cache, the build) cancels and everything
   else counts (the loop, the Parquet files, the close and its metrics). Printed: the median
   and the min-max of the pairs, the median as a ratio to the C loop's, the same difference
   over the children's CPU time, and the loop's own factor (meta.json
   ``loop.real_time_factor``). Targets: the PI sine (``thesis/sine_pi.yaml``) >= 0.5x the C
   loop, KP + PI (``thesis-rig/sine_kp_pi.yaml``) >= 1000x, the thesis's adaptive KP
   (``thesis-rig/sine_kp_thesis.yaml``, K = 10) >= 2000x; also the adaptive inverse KP of
   the Flexinol suite (``thesis/sine_kp.yaml``: K = 19 until issue 18's tuning chose the K = 10
   fit; issue 12's 300x). Each spec runs on the compiled
   executor when it covers it (``--set outputs.executor=compiled``), else on the Python one
   (said in the table); ``--no-python`` leaves out the Python executor's own factors of the
   PI sine and the adaptive KP.
2. A short run: the wall and CPU time of ``smaexp run thesis/sine_pi.yaml --set duration=1``
   end to end (a fresh interpreter each: imports, spec, build, run folder, close); target
   <= 0.5 s wall.
3. Sweep runs per minute of 20 s PI runs (``bench_sweep``: fresh sweeps of ``controller.kp``
   points, local pool) with ``-j 2`` (target >= 300; also ``-j 1`` unless ``--quick``), and
   the CPU time of one point (what two idle cores would do, whatever the load now).
4. Peak RSS (``ru_maxrss`` of a child ``smaexp run``) of the PI sine and the K = 19 KP for each
   ``--memory`` duration and the ratio of the longest to the shortest (target <= 1.3).

A figure whose pairs spread more than ``NOISY_SPREAD`` (upper / lower quartile; max / min
under 5 pairs), or in a quarter of whose pairs the 601 s run took no longer than the 61 s one,
gets no verdict (start-up noise swamped the runs).
Before each timed child (and each run of the C loop) the page cache's dirty pages are written
back (``os.sync``), so that a run does not pay for the previous one's files.
The children run with Python's bytecode cache on (``PYTHONDONTWRITEBYTECODE`` removed), as an
installed smaexp does. The load average is printed before and after: on a shared machine the
figures are lower bounds of what a quiet one gives. ``--quick``: 2 repeats, no memory, no
Python-executor factors, no K = 19 KP, 8 sweep points.
"""

from __future__ import annotations

import argparse
import json
import math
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
RIG = ROOT / "experiments" / "thesis-rig"
SHORT, LONG = 61.0, 601.0
PI_SINE = THESIS / "sine_pi.yaml"
#: (label, spec, target factor or None, target as a ratio to the C loop or None, in --quick)
RUNS = [("sine_pi", PI_SINE, None, 0.5, True),
        ("kp_pi", RIG / "sine_kp_pi.yaml", 1000.0, None, True),
        ("kp_thesis", RIG / "sine_kp_thesis.yaml", 2000.0, None, True),
        ("sine_kp", THESIS / "sine_kp.yaml", 300.0, None, False)]
SHORT_RUN_S, SHORT_TARGET_S = 1.0, 0.5
SWEEP_S, SWEEP_TARGET = 20.0, 300.0


def _load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f} on {os.cpu_count()} cores"


def _env() -> dict:
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


#: pairs whose factors spread wider than this (upper / lower quartile; max / min for fewer than
#: 5 pairs), or in which the 601 s runs of a quarter of the pairs took no longer than their
#: 61 s runs, measured start-up noise more than the runs: no verdict is drawn
NOISY_SPREAD = 2.5


def _noisy(xs: list[float]) -> bool:
    xs = sorted(xs)
    lo, hi = (xs[len(xs) // 4], xs[(3 * len(xs)) // 4]) if len(xs) >= 5 else (xs[0], xs[-1])
    return not math.isfinite(hi) or hi > NOISY_SPREAD * lo


def _spread(xs: list[float], fmt: str = "{:.0f}") -> str:
    return f"{fmt.format(statistics.median(xs))} ({fmt.format(min(xs))}-{fmt.format(max(xs))})"


def _last_meta(data: Path) -> dict:
    runs = sorted((data / "runs").iterdir(), key=lambda p: p.stat().st_mtime)
    return json.loads((runs[-1] / "meta.json").read_text())


def child_run(spec: Path, duration: float, data: Path, *sets: str,
              check: bool = True) -> tuple[float, float, float, dict | None]:
    """(wall s, CPU s, peak RSS MiB, its meta.json) of one ``smaexp run`` in a child process
    (with ``check=False`` a failed run gives a None meta)."""
    cmd = [sys.executable, "-m", "smaexp", "run", str(spec), "--set", f"duration={duration:g}",
           "--data", str(data), "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    import c_loop

    c_loop.settle()  # the previous run's dirty pages written back before this one is timed
    with tempfile.TemporaryFile() as out:  # (what it printed: a failed run says why on stdout)
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=out, env=_env(),
                                stderr=subprocess.STDOUT if check else subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        code = os.waitstatus_to_exitcode(status)
        if code != 0:
            if check:
                out.seek(0)
                said = out.read().decode(errors="replace").strip().splitlines()[-5:]
                raise SystemExit(f"{' '.join(cmd)} failed (exit {code})" + "".join(f"\n    {line}" for line in said))
            return wall, 0.0, 0.0, None
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0, _last_meta(data)


def executor_of(spec: Path, data: Path) -> str:
    """``compiled`` when the compiled executor covers ``spec`` (a 1 s run insisting on it
    succeeds; this also loads numba's cache), else ``python``."""
    _, _, _, meta = child_run(spec, 1.0, data, "outputs.executor=compiled", check=False)
    return "compiled" if meta is not None else "python"


def real_time_factor(spec: Path, executor: str, repeats: int, data: Path) -> dict:
    """Each interleaved pair's factor (wall and CPU), the loops' own factors, the medians."""
    child_run(spec, 1.0, data, f"outputs.executor={executor}")  # warm the caches
    pairs = []
    for _ in range(repeats):  # interleaved: a burst of load on a shared machine hits both
        pairs.append([child_run(spec, d, data, f"outputs.executor={executor}") for d in (SHORT, LONG)])
    span = LONG - SHORT

    def factor(a: float, b: float) -> float:
        return span / (b - a) if b > a else float("inf")

    ran = {r[3]["executor"] for p in pairs for r in p}
    if ran != {executor}:
        raise SystemExit(f"{spec.name}: asked for {executor}, ran {','.join(sorted(ran))}")
    return {"wall": [factor(s[0], l[0]) for s, l in pairs],
            "cpu": [factor(s[1], l[1]) for s, l in pairs],
            "loop": [l[3]["loop"]["real_time_factor"] for _, l in pairs],
            "short_s": statistics.median(s[0] for s, _ in pairs),
            "long_s": statistics.median(l[0] for _, l in pairs)}


def short_runs(repeats: int, data: Path) -> dict:
    """Wall and CPU of the 1 s PI spec end to end, ``repeats`` fresh interpreters."""
    child_run(PI_SINE, SHORT_RUN_S, data)  # bytecode and page caches
    runs = [child_run(PI_SINE, SHORT_RUN_S, data) for _ in range(repeats)]
    return {"wall": [r[0] for r in runs], "cpu": [r[1] for r in runs], "executor": runs[-1][3]["executor"]}


def sweep_rates(jobs: int, points: int, repeats: int) -> tuple[list[float], float]:
    """Each fresh sweep's runs/min and one run's median loop time (:mod:`bench_sweep`)."""
    import bench_sweep

    rates: list[float] = []
    _, loop, _ = bench_sweep._rate(points, SWEEP_S, repeats, rates_out=rates, jobs=jobs)
    return rates, loop


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=None, help="interleaved repeats (default 3, --quick 2)")
    ap.add_argument("--quick", action="store_true", help="issue 20's figures only, 2 repeats")
    ap.add_argument("--memory", default=None, help="run lengths (s) for peak RSS (default 600,6000; "
                                                   "'' or --quick skips)")
    ap.add_argument("--no-python", action="store_true", help="skip the Python executor's factors")
    ap.add_argument("--no-sweep", action="store_true")
    ap.add_argument("--only", default=None, help="comma-separated end-to-end specs to run (sine_pi, kp_pi, "
                                                 "kp_thesis, sine_kp), e.g. more --repeats of one")
    args = ap.parse_args()
    repeats = args.repeats or (2 if args.quick else 3)
    memory = args.memory if args.memory is not None else ("" if args.quick else "600,6000")
    no_python = args.no_python or args.quick
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)  # this process's own sweep workers too
    print(f"bench_scale: {_load()}; {repeats} repeats; medians (min-max)", flush=True)
    summary: list[tuple[str, str, str, bool | str | None]] = []
    import c_loop

    print("\n0. the plain C loop (benchmarks/c_loop/pi_sine.c: the PI sine's work per step, 1 kHz)")
    c = c_loop.measure(max(repeats, 3))
    cf = statistics.median(c["pairs"]) if c is not None else None  # as smaexp's: the pairs' median
    if c is not None:
        print(f"   {_spread(c['pairs'])}x real time end to end (61 s in {c['short_s'] * 1e3:.1f} ms, "
              f"601 s in {c['long_s'] * 1e3:.1f} ms; of the median walls {c['factor']:.0f}x)", flush=True)
        summary.append(("C loop", f"{_spread(c['pairs'])}x", "(yardstick)", None))

    with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp:
        data = Path(tmp)
        print(f"\n1. real-time factor end to end: 540 s / (wall of a {LONG:g} s run - of a {SHORT:g} s run), "
              f"per interleaved pair")
        print(f"   {'spec':<10} {'executor':<9} {'61 s wall':>9} {'601 s wall':>10} {'factor':>18} "
              f"{'vs C':>6} {'cpu factor':>18} {'loop only':>9}  target")
        only = set(args.only.split(",")) if args.only else None
        for name, spec, goal, goal_c, in_quick in RUNS:
            if (args.quick and not in_quick and only is None) or (only is not None and name not in only):
                continue
            execs = [executor_of(spec, data)]
            if not no_python and name in ("sine_pi", "kp_thesis") and execs[0] != "python":
                execs.append("python")
            for i, executor in enumerate(execs):
                f = real_time_factor(spec, executor, repeats, data)
                med = statistics.median(f["wall"])
                ratio = f"{med / cf:.2g}x" if cf else "-"
                target, met = "", None
                if i == 0 and goal is not None:
                    target, met = f">= {goal:g}x", med >= goal
                elif i == 0 and goal_c is not None and cf:
                    target, met = f">= {goal_c:g}x C loop ({goal_c * cf:.0f}x)", med >= goal_c * cf
                if target and _noisy(f["wall"]):  # start-up noise, not the run: no verdict
                    met = "noisy"
                print(f"   {name:<10} {executor:<9} {f['short_s']:8.2f}s {f['long_s']:9.2f}s "
                      f"{_spread(f['wall']) + 'x':>18} {ratio:>6} {_spread(f['cpu']) + 'x':>18} "
                      f"{statistics.median(f['loop']):8.0f}x  {target}", flush=True)
                if target:
                    summary.append((f"{name} ({executor}) end to end", f"{_spread(f['wall'])}x "
                                    f"({med / cf:.2f}x C)" if cf else f"{_spread(f['wall'])}x", target, met))

        print(f"\n2. a short run: `smaexp run thesis/sine_pi.yaml --set duration={SHORT_RUN_S:g}`, "
              f"fresh interpreter, {max(repeats, 5)} runs")
        s = short_runs(max(repeats, 5), data)
        wall_med = statistics.median(s["wall"])
        print(f"   wall {_spread(s['wall'], '{:.3f}')} s   CPU {_spread(s['cpu'], '{:.3f}')} s   "
              f"({s['executor']} loop)   target <= {SHORT_TARGET_S:g} s wall", flush=True)
        summary.append(("1 s PI spec, wall", f"{_spread(s['wall'], '{:.3f}')} s", f"<= {SHORT_TARGET_S:g} s",
                        wall_med <= SHORT_TARGET_S))
        summary.append(("1 s PI spec, CPU", f"{_spread(s['cpu'], '{:.3f}')} s", "", None))

        if not args.no_sweep:
            points = 8 if args.quick else 16
            print(f"\n3. sweep throughput: fresh sweeps of {points} points of {SWEEP_S:g} s PI runs "
                  f"(bench_sweep, local pool), {repeats} sweeps each")
            for jobs in ((2,) if args.quick else (1, 2)):
                rates, loop = sweep_rates(jobs, points, repeats)
                target = f">= {SWEEP_TARGET:g} runs/min" if jobs == 2 else ""
                print(f"   -j {jobs}   {_spread(rates, '{:.0f}')} runs/min   (one run's loop {loop:.2f} s)"
                      f"   {target}", flush=True)
                if jobs == 2:
                    summary.append(("sweep -j 2, 20 s PI runs", f"{_spread(rates)} runs/min", target,
                                    statistics.median(rates) >= SWEEP_TARGET))
            import bench_sweep

            cpu = bench_sweep.cpu_per_run(SWEEP_S, repeats)
            print(f"   CPU time of one point (a worker's run, in process): {cpu:.3f} s, so 2 idle cores "
                  f"would do ~{120 / cpu:.0f} runs/min (derived from CPU time, not measured)", flush=True)
            summary.append(("sweep, 2 idle cores (from CPU)", f"~{120 / cpu:.0f} runs/min", "(derived)", None))

        durations = [float(d) for d in memory.split(",") if d]
        if durations:
            print("\n4. peak RSS of `smaexp run SPEC` (compiled executor)")
            for name, spec in (("sine_pi", PI_SINE), ("sine_kp", THESIS / "sine_kp.yaml")):
                peaks = {}
                for d in durations:
                    wall, _, peak, _ = child_run(spec, d, data)
                    peaks[d] = peak
                    print(f"   {name:<9} {d:>8g} s   peak {peak:7.1f} MiB   wall {wall:6.2f} s", flush=True)
                lo, hi = min(durations), max(durations)
                r = peaks[hi] / peaks[lo]
                print(f"   {name:<9} ratio {hi:g} s / {lo:g} s: {r:.3f}  (target <= 1.3)")
                summary.append((f"{name} peak RSS {hi:g} s / {lo:g} s", f"{r:.3f}", "<= 1.3", r <= 1.3))

    print("\nsummary (medians, min-max of the repeats)")
    for what, got, target, met in summary:
        mark = ("" if met is None else f"  no verdict: the pairs' quartiles spread more than {NOISY_SPREAD:g}x "
                "(start-up noise; more --repeats, a quieter machine)" if met == "noisy"
                else "  met" if met else "  NOT met")
        print(f"   {what:<34} {got:<30} {target}{mark}")
    print(f"\nbench_scale: {_load()}")


if __name__ == "__main__":
    main()
