"""How a sweep scales (issue 12.3; the sweep figures of 12.4): runs per minute of one sweep on
1 and 2 local workers and on a Dask LocalCluster of 1 and 2 workers, on this machine.

    .venv/bin/python benchmarks/bench_sweep.py [--points 8] [--duration 20] [--repeats 3] [--no-dask]

Each measurement is a fresh sweep (``fresh=True``, a new data folder) of N points
(``controller.kp`` values) of experiments/thesis/sine_pi.yaml with ``--set duration=D``;
runs/min = N / the sweep's wall time (:func:`smaexp.sweep.run_sweep`: the reuse check,
dispatch, every run, the table kept current), median of the repeats. The planning
(validating every point) is timed apart. The local pool's forkserver is started once before
(a cold first sweep pays one interpreter start more); each LocalCluster is started once,
outside the timing. Also printed: one run's median loop time (the table's ``wall_s``), the
client's cost of storing one run that a Dask worker shipped back (what bounds a large
cluster), the CPU time of one run (what an idle core would do, whatever the load now), and
the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from smaexp.sweep import plan_sweep, run_sweep
from smaexp.sweep.remote import store_shipped_run

SPEC = Path(__file__).resolve().parents[1] / "experiments" / "thesis" / "sine_pi.yaml"


def _plan(points: int, duration: float, data: str, remote: bool = False):
    kps = ",".join(f"{8 + 0.5 * i:g}" for i in range(points))
    return plan_sweep(SPEC, [f"controller.kp={kps}"], fixed=[f"duration={duration:g}"], data_root=data,
                      remote=remote)


def _rate(points: int, duration: float, repeats: int, rates_out: list | None = None,
          **backend) -> tuple[float, float, list[float]]:
    """(median runs/min, median run loop time s, planning times s) over fresh sweeps;
    ``rates_out``: each sweep's runs/min is appended to it."""
    rates, loops, plans = [], [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as data:
            t0 = time.perf_counter()
            plan = _plan(points, duration, data, remote="dask" in backend)
            plans.append(time.perf_counter() - t0)
            res = run_sweep(plan, data, fresh=True, **backend)
            assert (res.table["status"] == "completed").all(), res.table[["status", "reason"]]
            rates.append(60.0 * points / res.wall_s)
            loops.extend(res.table["wall_s"].tolist())
    if rates_out is not None:
        rates_out.extend(rates)
    return statistics.median(rates), statistics.median(loops), plans


def client_store_cost(duration: float, repeats: int = 5) -> tuple[float, int]:
    """Median seconds to write one shipped run (its files as bytes) into a store, and its size."""
    with tempfile.TemporaryDirectory() as data:
        res = run_sweep(_plan(1, duration, data), data, jobs=1, fresh=True)
        run_dir = Path(data) / "runs" / res.table["run_id"][0]
        files = {p.relative_to(run_dir).as_posix(): p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    times = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as data:
            t0 = time.perf_counter()
            store_shipped_run(data, "run", files)
            times.append(time.perf_counter() - t0)
    return statistics.median(times), sum(len(b) for b in files.values())


def measure(points: int = 8, duration: float = 20.0, repeats: int = 3, dask: bool = True) -> dict:
    """The sweep figures: ``{"rows": [(backend, runs/min, one run's loop s)], "plan_s",
    "client_store_s", "run_bytes"}`` (for issue 12.4's script that prints every ratio)."""
    with tempfile.TemporaryDirectory() as data:  # start the forkserver once
        run_sweep(_plan(1, 1.0, data), data, jobs=1, fresh=True)
    rows, plans = [], []
    for jobs in (1, 2):
        rate, loop, p = _rate(points, duration, repeats, jobs=jobs)
        rows.append((f"local -j {jobs}", rate, loop))
        plans += p
    if dask:
        import distributed
        from smaexp.sweep.remote import _quiet_cluster

        for n in (1, 2):
            with _quiet_cluster(distributed.LocalCluster, n) as cluster:
                rate, loop, _ = _rate(points, duration, repeats, dask=cluster.scheduler_address)
            rows.append((f"Dask LocalCluster, {n} worker{'s' if n > 1 else ''}", rate, loop))
    cost, size = client_store_cost(duration)
    return {"rows": rows, "plan_s": statistics.median(plans), "client_store_s": cost, "run_bytes": size}


def cpu_per_run(duration: float, repeats: int = 3) -> float:
    """Median CPU seconds (this process: ``time.process_time``) of one run of the benchmark's
    spec through :func:`smaexp.run.session.execute`, what a worker spends on a point whatever
    the other load on the machine (which stretches wall time, not CPU time)."""
    from smaexp.compiled.planning import runs_many
    from smaexp.compiled.warmup import cache_ready
    from smaexp.run.session import execute

    runs_many(cache_ready)  # as a worker does (smaexp.sweep.worker.run_point)
    times = []
    with tempfile.TemporaryDirectory() as data:
        loaded = _plan(1, duration, data).points[0].loaded
        for _ in range(repeats + 1):  # the first warms caches (numba, imports)
            t0 = time.process_time()
            execute(loaded, data)
            times.append(time.process_time() - t0)
    return statistics.median(times[1:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated s per run (1 kHz)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-dask", action="store_true")
    a = ap.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    print(f"sweep of {a.points} runs of sine_pi.yaml, {a.duration:g} s at 1 kHz each; median of {a.repeats}")
    m = measure(a.points, a.duration, a.repeats, dask=not a.no_dask)
    rows = m["rows"]
    print(f"planning (validate + hash {a.points} points): median {m['plan_s']:.2f} s")
    print(f"{'backend':<32} {'runs/min':>9} {'run loop (s)':>13} {'vs local -j 1':>14}")
    for name, rate, loop in rows:
        print(f"{name:<32} {rate:9.1f} {loop:13.2f} {rate / rows[0][1]:13.2f}x")
    cost = m["client_store_s"]
    print(f"client: storing one shipped run ({m['run_bytes'] / 2**20:.1f} MiB) takes {1000 * cost:.0f} ms "
          f"(median), so one client writes at most ~{60 / cost:.0f} runs/min of this size")
    cpu = cpu_per_run(a.duration, a.repeats)
    print(f"CPU time of one run: {cpu:.2f} s (median), so an idle core does ~{60 / cpu:.0f} runs/min "
          f"and N idle cores about N times that (derived from CPU time, not measured wall time)")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
