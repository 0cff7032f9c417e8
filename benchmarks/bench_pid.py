"""Cost of one PID controller step, as the runner calls it (1 kHz, plain Python loop).

Target: about 1-2 us per ``step`` so that a run with the plant stays >= 100x real time.
Prints the median over repeats of the per-step cost in microseconds, for the bare law
(``PID.update``), the controllers' ``step`` (dict in, dict out) in both actuation modes, and
the open-loop controller. Run: ``.venv/bin/python benchmarks/bench_pid.py``.
"""

from __future__ import annotations

import math
import statistics
import time

from smaexp.control.pid import PID, DisplacementPID, OpenLoopVoltage, TemperaturePID

N = 20_000
REPEATS = 7
DT = 1e-3


def _measurements(n: int) -> list[dict[str, float]]:
    return [{"displacement": 0.5 + 0.4 * math.sin(0.01 * k), "temperature": 50.0 + 10.0 * math.sin(0.01 * k)}
            for k in range(n)]


def _time(fn) -> float:
    runs = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn()
        runs.append((time.perf_counter() - t0) / N * 1e6)
    return statistics.median(runs)


def main() -> None:
    meas = _measurements(N)
    ys = [m["displacement"] for m in meas]

    def loop_overhead():
        for k in range(N):
            m = meas[k]
            m["displacement"]

    def bare():
        pid = PID(kp=2.0, ki=5.0, kd=0.05, output_limits=(0.0, 7.0), derivative_tau=0.01)
        upd = pid.update
        for y in ys:
            upd(1.0, y, DT)

    def controller(c):
        def run():
            c.reset()
            step = c.step
            for k in range(N):
                step(k * DT, 1.0, meas[k], DT)
        return run

    base = _time(loop_overhead)
    rows = [
        ("loop overhead (index + dict read)", base),
        ("PID.update (bare law)", _time(bare)),
        ("DisplacementPID.step, voltage", _time(controller(DisplacementPID(kp=2.0, ki=5.0, kd=0.05)))),
        ("DisplacementPID.step, power", _time(controller(
            DisplacementPID(kp=2.0, ki=5.0, actuation="power", resistance_ohm=4.0)))),
        ("TemperaturePID.step, voltage", _time(controller(TemperaturePID(kp=0.3, ki=0.5, kd=0.01)))),
        ("OpenLoopVoltage.step", _time(controller(OpenLoopVoltage()))),
    ]
    print(f"median of {REPEATS} repeats x {N} steps")
    for name, us in rows:
        print(f"  {name:40s} {us:6.3f} us/step")


if __name__ == "__main__":
    main()
