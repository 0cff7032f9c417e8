"""Cost of one ``SimulatedWire.step`` as the runner calls it (1 kHz, plain Python loop).

Target: about 3 us per step or less, so that a closed-loop run with a PID controller goes
>= 100x real time at dt = 1 ms. Prints the median over repeats (the machine is shared: medians)
of the per-step cost in microseconds for

- ``steady``: constant voltage, wire settled outside the transformation range;
- ``sweep``: a slow voltage sine that cycles the wire through the transformation (hysteresis
  memory, latent heat, minor loops);
- ``faults``: the sweep with five scheduled faults (sensor, ambient and load events);
- ``pid loop``: ``DisplacementPID`` + plant tracking a 0.05 Hz sinusoid, as the runner loop does
  (controller step, plant step), with the real-time factor 1 ms / cost.

Run: ``.venv/bin/python benchmarks/bench_plant.py``.
"""

from __future__ import annotations

import math
import statistics
import time

from smaexp.plants.sma import SimulatedWire

N = 20_000
REPEATS = 7
DT = 1e-3


def _median_us(make, body) -> float:
    runs = []  # CPU time of this process: less disturbed by other jobs on the shared machine
    for _ in range(REPEATS):
        state = make()
        t0 = time.process_time()
        body(state)
        runs.append((time.process_time() - t0) / N * 1e6)
    return statistics.median(runs)


def _sweep_volts(n: int, offset_s: float = 0.0) -> list[float]:
    # 1.6 V +- 1.5 V at 0.03 Hz plus 0.5 V at 0.3 Hz: the wire swings between about 37 and
    # 96 C, full loops with minor loops, about 64 % of the steps inside the transformation range
    out = []
    for k in range(n):
        t = offset_s + k * DT
        out.append(max(0.0, 1.6 + 1.5 * math.sin(2 * math.pi * 0.03 * t) + 0.5 * math.sin(2 * math.pi * 0.3 * t)))
    return out


def main() -> None:
    volts = _sweep_volts(N, offset_s=20.0)

    def make_steady():
        p = SimulatedWire()
        for _ in range(2000):
            p.step(2.0, DT)
        return p

    def steady(p):
        step = p.step
        for _ in range(N):
            step(2.0, DT)

    def make_sweep(faults=()):
        def make():
            p = SimulatedWire(faults=list(faults))
            for v in _sweep_volts(20_000):      # 20 s warm-up: into the loop
                p.step(v, DT)
            return p
        return make

    def sweep(p):
        step = p.step
        for v in volts:
            step(v, DT)

    faults = [
        {"kind": "noise_burst", "at": 21.0, "duration": 2.0, "channel": "temperature", "sigma": 1.0},
        {"kind": "dropout", "at": 24.0, "duration": 0.5, "channel": "displacement"},
        {"kind": "stuck", "at": 30.0, "duration": 3.0, "channel": "temperature"},
        {"kind": "ambient_step", "at": 32.0, "ambient_c": 25.0},
        {"kind": "load_change", "at": 35.0, "mass_g": 600.0},
    ]

    rows = [
        ("steady", _median_us(make_steady, steady)),
        ("sweep", _median_us(make_sweep(), sweep)),
        ("faults", _median_us(make_sweep(faults), sweep)),
    ]

    try:
        from smaexp.control.pid import DisplacementPID
    except ImportError:  # the controller package is another engineer's; skip if absent
        DisplacementPID = None
    if DisplacementPID is not None:
        refs = [8.0 + 4.0 * math.sin(2 * math.pi * 0.05 * k * DT) for k in range(N)]

        def make_loop():
            plant = SimulatedWire()
            ctrl = DisplacementPID(kp=0.6, ki=1.5, v_max=plant.supply_range_v[1])
            ctrl.reset()
            return plant, ctrl

        def loop(state):
            plant, ctrl = state
            meas = plant.reset()
            cstep, pstep = ctrl.step, plant.step
            for k in range(N):
                cmd = cstep(k * DT, refs[k], meas, DT)
                meas = pstep(cmd["voltage"], DT)

        rows.append(("pid loop", _median_us(make_loop, loop)))

    print(f"SimulatedWire.step, median of {REPEATS} x {N} steps (us/step):")
    for name, us in rows:
        print(f"  {name:10s} {us:7.2f} us/step   {DT * 1e6 / us:7.0f}x real time at dt = 1 ms")


if __name__ == "__main__":
    main()
