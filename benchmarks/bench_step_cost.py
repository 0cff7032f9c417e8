"""What one step of the compiled loop costs, and where (issue 20.2: profile first).

    .venv/bin/python benchmarks/bench_step_cost.py [--spec experiments/thesis/sine_pi.yaml]
                                                   [--seconds 120] [--repeats 7]

The spec's run is taken by the compiled executor (:class:`smaexp.compiled.executor.CompiledSteps`)
for ``--seconds`` of simulated time in its blocks (32768 steps), as ``smaexp run`` takes it, and
the whole block call (``run_steps``) is timed. Then each part of the step is timed alone, in
a compiled loop of its own over the inputs that run recorded, from copies of the state the run
started from: the wire (``wire_step``: heat balance, kinetics, reversal stack), the two sensors
(``sensor_read`` with their noise), the controller (``pid_update`` for a PID; for the other
controllers the remainder says it), the safety checks (``safety_check``) and the row's column
stores (the eleven columns ``run_steps`` writes per step, plus the PID's three). What the
parts do not add up to is the loop's own (branches, the block's bookkeeping; the parts in one
loop also overlap in the CPU, so the remainder may be small or negative). Around the block call
the executor's Python per block is timed as the run does it: the reference's evaluation, the
sensors' noise draws (numpy), taking the columns. Times are this thread's CPU time
(``time.thread_time``: a shared machine's other load does not stretch it), the minimum over
``--repeats``, in ns per step.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]


def _harnesses():
    """The timing loops, compiled on first use (they call the loop's own kernels)."""
    from smaexp.compiled._loop_kernel import pid_update, safety_check, sensor_read
    from smaexp.plants._wire_kernel import wire_step

    @njit(nogil=True)
    def wire(par, st, mem, vs, dt):
        acc = 0.0
        for k in range(vs.shape[0]):
            wire_step(par, st, mem, vs[k], dt, False)
            acc += st[1]
        return acc

    @njit(nogil=True)
    def sensors(sen, sy, temps, disps, dt, zt, zd, zi):
        acc = 0.0
        for k in range(temps.shape[0]):
            acc += sensor_read(sen, sy, 0, temps[k], dt, zt, zi)
            acc += sensor_read(sen, sy, 1, disps[k], dt, zd, zi)
        return acc

    @njit(nogil=True)
    def pid(pp, ps, refs, ds, dt):
        acc = 0.0
        for k in range(refs.shape[0]):
            acc += pid_update(pp, ps, refs[k], ds[k], dt)
        return acc

    @njit(nogil=True)
    def safety(sf, ss, trip, ts, temps, disps, curs, vs):
        acc = 0.0
        for k in range(ts.shape[0]):
            acc += safety_check(sf, ss, trip, ts[k], temps[k], disps[k], curs[k], vs[k])
        return acc

    @njit(nogil=True)
    def columns(out, rows, x):
        n = out.shape[1]
        for o in range(n):
            for c in range(rows.shape[0]):
                out[rows[c], o] = x[o] + c
        return out[0, n - 1]

    return wire, sensors, pid, safety, columns


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--spec", default=str(ROOT / "experiments" / "thesis" / "sine_pi.yaml"))
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()

    from smaexp.build import build
    from smaexp.compiled import _loop_kernel as L
    from smaexp.compiled.executor import CompiledSteps
    from smaexp.loop.reference import evaluate
    from smaexp.loop.runner import StopFlag
    from smaexp.spec import load_spec

    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    block = CompiledSteps.block_rows

    loaded = load_spec(a.spec, [f"duration={a.seconds:g}", "outputs.executor=compiled"])
    b = build(loaded)
    ex = CompiledSteps(b.plant, b.controller, b.safety, StopFlag(), b.dt)
    ex.start(loaded.spec.seed)
    n = b.n_steps
    dt = b.dt
    copies = lambda: {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(ex).items()}  # noqa: E731
    start_state = copies()

    # the whole block calls, and the executor's Python around them
    best_run = best_ref = best_draw = best_take = float("inf")
    for _ in range(a.repeats):
        for k, v in start_state.items():
            setattr(ex, k, v.copy() if isinstance(v, np.ndarray) else v)
        ex.z = [z.copy() for z in start_state["z"]]
        t_run = t_ref = t_draw = t_take = 0.0
        cols_all = []
        k = 0
        while k < n:
            m = min(block, n - k)
            t0 = time.thread_time()
            ref = evaluate(b.reference, dt, k, k + m)
            t1 = time.thread_time()
            ex._draw(m + 1)
            t2 = time.thread_time()
            ex._draw = lambda m: None  # noqa: E731 (drawn above: time run_steps alone)
            got = ex.run(k, ref, 0, m)
            del ex._draw
            t3 = time.thread_time()
            rows, cols = ex.take()
            t4 = time.thread_time()
            cols_all.append(cols)
            t_ref += t1 - t0
            t_draw += t2 - t1
            t_run += t3 - t2
            t_take += t4 - t3
            k += got
        best_run, best_ref = min(best_run, t_run), min(best_ref, t_ref)
        best_draw, best_take = min(best_draw, t_draw), min(best_take, t_take)
    rec = {name: np.concatenate([c[name] for c in cols_all]) for name in cols_all[0]}
    ns = lambda s: 1e9 * s / n  # noqa: E731

    wire, sensors, pid, safety, columns = _harnesses()
    st0 = start_state
    v = np.ascontiguousarray(rec["voltage"])
    temps = np.ascontiguousarray(rec["temperature_true"])
    disps = np.ascontiguousarray(rec["displacement_true"])
    ts = np.arange(n) * dt
    refs = evaluate(b.reference, dt, 0, n)
    d_meas = np.ascontiguousarray(rec["displacement"])
    t_meas = np.ascontiguousarray(rec["temperature"])
    cur = np.ascontiguousarray(rec["current"])
    zt = np.ascontiguousarray(np.concatenate([st0["z"][0], np.random.default_rng(0).standard_normal(n + 1)]))
    zd = np.ascontiguousarray(np.concatenate([st0["z"][1], np.random.default_rng(1).standard_normal(n + 1)]))
    rows = np.array([L.O_D, L.O_T, L.O_DT, L.O_TT, L.O_CUR, L.O_XI, L.O_V, L.O_P, L.O_I, L.O_DD,
                     L.O_DUTY], dtype=np.int64)
    out = np.empty((L.NCOL, n))
    parts = {}

    def timed(name, fn, *args):
        best = float("inf")
        for _ in range(a.repeats + 1):  # the first compiles
            fresh_args = [x.copy() if isinstance(x, np.ndarray) else x for x in args]
            t0 = time.thread_time()
            fn(*fresh_args)
            best = min(best, time.thread_time() - t0)
        parts[name] = ns(best)

    timed("wire (wire_step)", wire, st0["par"], st0["st"], st0["mem"], v, dt)
    timed("sensors (2 x sensor_read)", sensors, st0["sen"], st0["sy"], temps, disps, dt, zt, zd,
          np.zeros(2, dtype=np.int64))
    if ex.kind in (L.C_PID_D,):
        timed("controller (pid_update)", pid, st0["pp"], st0["ps"], refs, d_meas, dt)
    timed("safety (safety_check)", safety, st0["sf"], st0["ss"], st0["trip"], ts, t_meas, d_meas, cur, v)
    timed(f"columns ({rows.size} stores)", columns, out, rows, ts)

    whole = ns(best_run)
    print(f"{Path(a.spec).name}: {n} steps ({a.seconds:g} s at {1 / dt:g} Hz), blocks of {block}; "
          f"ns per step, minimum of {a.repeats}")
    print(f"  compiled block call (run_steps)       {whole:7.1f} ns   ({1e9 / whole / (1 / dt):.0f}x real time)")
    for name, x in parts.items():
        print(f"    {name:<34} {x:7.1f} ns")
    print(f"    {'the rest (loop, branches, overlap)':<34} {whole - sum(parts.values()):7.1f} ns")
    print("  the executor's Python per block, per step:")
    print(f"    {'reference (evaluate)':<34} {ns(best_ref):7.1f} ns")
    print(f"    {'noise draws (numpy)':<34} {ns(best_draw):7.1f} ns")
    print(f"    {'take (columns, sync back)':<34} {ns(best_take):7.1f} ns")
    total = whole + ns(best_ref) + ns(best_draw) + ns(best_take)
    print(f"  loop and executor together            {total:7.1f} ns   ({1e9 / total / (1 / dt):.0f}x real time; "
          f"the Parquet files are written beside it, in a worker thread)")


if __name__ == "__main__":
    sys.exit(main())
