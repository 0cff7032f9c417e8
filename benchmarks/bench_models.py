"""Throughput of the KP and GLO-MAP kernels, and the thesis's Ch. IV-E identification case.

Run: ``python benchmarks/bench_models.py [--repeats 7] [--n 2000000]``. Prints medians over
repeats after a warm-up (compile) call; single thread. Targets at K = 16: forward predict
>= 5 M samples/s, adaptive law >= 3 M samples/s (same figures for GLO-MAP), and one
``KPMemory.step`` / ``partial_fit`` call of a few microseconds from Python.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from smaexp.models.glomap import GloMapModel
from smaexp.models.kp import (
    KPModel,
    eq29_bounds,
    thesis_ch4_plant,
    thesis_eq27_input,
)


def median_time(fn, repeats: int) -> float:
    fn()  # warm-up: compile / load the numba cache
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def exciting(n: int, rng) -> np.ndarray:
    """Random walk reflected into [-0.1, 1.1]: frequent reversals, no plateaus."""
    steps = rng.normal(0, 0.02, n)
    w = np.cumsum(steps)
    return -0.1 + 1.2 * (1.0 - np.abs(w % 2.0 - 1.0))  # reflected walk over [-0.1, 1.1]


def bench_kp(n: int, repeats: int, K: int) -> None:
    rng = np.random.default_rng(0)
    u = exciting(n, rng)
    y = np.sin(4 * u)
    m = KPModel(K=K, input_range=(0.0, 1.0), theta_init="eq28").init_weights()
    t = median_time(lambda: m.predict(u), repeats)
    print(f"KP  K={K:2d} predict        {n / t / 1e6:7.2f} M samples/s")
    lo, hi = eq29_bounds(K)

    def run_adapt():
        m.init_weights()
        m.adapt(u, y, 1e-3, 20.0, lo, hi)

    t = median_time(run_adapt, repeats)
    print(f"KP  K={K:2d} adapt (bounds) {n / t / 1e6:7.2f} M samples/s")

    mem = m.new_memory()
    us = u[:20000].tolist()
    ys = y[:20000].tolist()

    def loop_step():
        for x in us:
            mem.step(x)

    t = median_time(loop_step, repeats)
    print(f"KP  K={K:2d} KPMemory.step  {t / len(us) * 1e6:7.2f} us/call (Python loop)")

    def loop_pf():
        for x, v in zip(us, ys):
            m.partial_fit(x, v, 1e-3, 20.0, lo, hi)

    t = median_time(loop_pf, repeats)
    print(f"KP  K={K:2d} partial_fit    {t / len(us) * 1e6:7.2f} us/call (Python loop)")


def bench_glomap(n: int, repeats: int) -> None:
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, n)
    y = np.sin(4 * x)
    for ne, deg, thesis in [(1, 3, True), (8, 3, False)]:
        g = GloMapModel(n_elements=ne, degree=deg, thesis_form=thesis).fit(x[:5000], y[:5000])
        t = median_time(lambda: g.predict(x), repeats)
        tag = f"GLO n_el={ne} deg={deg}{' thesis' if thesis else ''}"
        print(f"{tag:28s} predict {n / t / 1e6:7.2f} M samples/s")
        t = median_time(lambda: g.adapt(x, y, 1e-3, 10.0), repeats)
        print(f"{tag:28s} adapt   {n / t / 1e6:7.2f} M samples/s")
    G = 10.0 * np.eye(8)
    g = GloMapModel(n_elements=1, degree=3, thesis_form=True)
    t = median_time(lambda: g.adapt(x, y, 1e-3, G), repeats)
    print(f"{'GLO thesis, matrix gain':28s} adapt   {n / t / 1e6:7.2f} M samples/s")
    xs, ys = x[:20000].tolist(), y[:20000].tolist()

    def loop_pf():
        for a, b in zip(xs, ys):
            g.partial_fit(a, b, 1e-3, 10.0)

    t = median_time(loop_pf, repeats)
    print(f"{'GLO thesis':28s} partial_fit {t / len(xs) * 1e6:6.2f} us/call (Python loop)")


def ch4_case() -> None:
    """Thesis Ch. IV-E: identify the inverse of a K=20 KP plant for 30 s, then predict with
    the fixed model."""
    dt = 1e-3
    t = np.arange(0, 60, dt)
    u = thesis_eq27_input(t)
    y = thesis_ch4_plant().predict(u)
    n30 = int(30 / dt)
    inv = KPModel(K=16, input_range=(0.1, 1.09), a=0.066, theta_init="eq28")
    lo, hi = eq29_bounds(16)
    e = inv.adapt(y[:n30], u[:n30], dt, 20.0, lo, hi)
    rms = lambda v: float(np.sqrt(np.mean(v ** 2)))
    print(f"Ch. IV-E plant output range        [{y.min():.3f}, {y.max():.3f}]")
    print(f"adaptive a-priori error RMS  0-5 s {rms(e[:5000]):7.3f} C, 25-30 s "
          f"{rms(e[-5000:]):7.3f} C")
    up = inv.predict(y)
    for a, b in [(0, 30), (5, 30), (30, 60)]:
        sl = slice(int(a / dt), int(b / dt))
        err = u[sl] - up[sl]
        print(f"fixed model after 30 s, {a:2d}-{b:2d} s: RMS {rms(err):6.3f} C, "
              f"relative RMS {rms(err) / rms(u[sl]):.4f} (RMS error / RMS output)")
    ls = KPModel(K=16, input_range=(0.1, 1.09), a=0.066).fit(y[:n30], u[:n30], bounds="eq29")
    print(f"offline bounded LS (eq. 29) on 0-30 s: RMS {ls.fit_rms_:6.3f} C")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2_000_000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    for K in (10, 16):
        bench_kp(args.n, args.repeats, K)
    bench_glomap(args.n, args.repeats)
    ch4_case()


if __name__ == "__main__":
    main()
