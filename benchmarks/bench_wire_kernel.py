"""The compiled wire kernel against the Python ``SimulatedWire.step`` (truth only, no sensors in
the kernel): cost per step, and that both give the same truth bit for bit on the same drive.

Wires: the thesis wire (voltage drive, hanging mass) and a PWM wire with a bias spring (the
spring's implicit step: a few Newton iterations per step). Drive: a slow voltage sine with a
faster one on top (full loops with nested minor loops), 1 kHz. Prints medians of several
repeats of CPU time (the machine is shared) and the load average; start-up (numba's cache or
compile) excluded.

Run: ``.venv/bin/python benchmarks/bench_wire_kernel.py``.
"""

from __future__ import annotations

import math
import os
import statistics
import time

import numpy as np

from smaexp.plants import wire_sim
from smaexp.plants.sma import SimulatedWire

N = 20_000
REPEATS = 7
DT = 1e-3
WIRES = {
    "thesis wire, voltage": (dict(), 6.9),
    "pwm + spring": (dict(actuator={"kind": "pwm", "supply_v": 24.0},
                          spring={"rate_n_per_mm": 0.35, "preload_n": 5.0}), 10.0),
}


def drive(n: int, vmax: float) -> np.ndarray:
    t = np.arange(n) * DT
    return vmax * np.maximum(0.0, 0.45 + 0.45 * np.sin(2 * math.pi * 0.3 * t)
                             + 0.15 * np.sin(2 * math.pi * 3.1 * t))


def python_us(kw: dict, volts: np.ndarray) -> tuple[float, np.ndarray]:
    runs, last = [], None
    for _ in range(REPEATS):
        p = SimulatedWire(**kw)
        vs = volts.tolist()
        t0 = time.process_time()
        rows = [p.step(v, DT) for v in vs]
        runs.append((time.process_time() - t0) / len(vs) * 1e6)
        last = rows
    truth = np.array([r["displacement_true"] for r in last])
    return statistics.median(runs), truth


def kernel_us(kw: dict, volts: np.ndarray) -> tuple[float, np.ndarray]:
    wire_sim.run(SimulatedWire(**kw), volts[:10], DT)      # load the compiled code
    runs, out = [], None
    for _ in range(REPEATS):
        p = SimulatedWire(**kw)
        t0 = time.process_time()
        out = wire_sim.run(p, volts, DT)
        runs.append((time.process_time() - t0) / len(volts) * 1e6)
    return statistics.median(runs), out[1:, wire_sim.O_DISP]


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          f"median of {REPEATS} x {N} steps at dt = 1 ms, CPU time")
    for name, (kw, vmax) in WIRES.items():
        volts = drive(N, vmax)
        py, a = python_us(kw, volts)
        kn, b = kernel_us(kw, volts)
        same = "bit-identical" if np.array_equal(a, b) else "DIFFERENT"
        print(f"  {name:22s} python {py:7.3f} us/step   kernel {kn * 1e3:7.1f} ns/step   "
              f"{py / kn:6.0f}x   truth {same}")


if __name__ == "__main__":
    main()
