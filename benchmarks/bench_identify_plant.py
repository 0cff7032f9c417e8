"""identify-plant at full size: two 70 s open-loop runs at 100 Hz, four validation runs.

Data: the synthetic PWM rig of ``experiments/twin`` (a 1.2 m, 0.015 in wire against a bias
spring, 24 V PWM at duty 0-0.2, LVDT noise 10 um; parameters far from the defaults), recorded
with the Python plant. The fit starts from the default (thesis) wire: geometry, ambient and
alloy unknown, as with a real rig. Also a wire of another kind (a Preisach-type KP hysteresis,
no latent heat, convection rising with temperature) to see the fit degrade.

Prints the fit's wall time (median of the repeats; the target is under 2 minutes on 2 cores),
the per-run RMS and the mean validation RMS as a fraction of the stroke, and the load average
(the machine may be shared: medians, and say so).

Run: ``.venv/bin/python benchmarks/bench_identify_plant.py [repeats]``.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from smaexp.ident import synthetic as S
from smaexp.ident.plant_fit import fit_plant
from smaexp.ident.recordings import Recording

DT, DUR = 0.01, 70.0
RIG = yaml.safe_load((Path(__file__).resolve().parents[1] / "experiments" / "twin" / "rig_ramps.yaml")
                     .read_text())["plant"]
DRIVES = {
    "ramps": S.ramps(DUR, DT, 0.2),
    "steps": S.steps([0, 0.1, 0.2, 0.05, 0.15, 0.0], DUR / 6, DT),
    "loops": S.loops(DUR, DT, 0.2),
    "steps2": S.steps([0, 0.16, 0.08, 0.2, 0.12, 0.0], DUR / 6, DT),
    "ramps-low": S.ramps(DUR, DT, 0.14),
    "steps3": S.steps([0, 0.06, 0.12, 0.18, 0.09, 0.0], DUR / 6, DT),
}
OFFSETS = (-0.06, -1.46, -0.4, -0.9, -0.2, -1.1)   # runs start at different LVDT positions


def rig_runs() -> list[Recording]:
    out = []
    for i, (name, d) in enumerate(DRIVES.items()):
        plant = dict(RIG, lvdt={"noise": 0.01, "quantization": 0.001, "offset": OFFSETS[i]})
        out.append(S.record(plant, d, DT, seed=i, name=name))
    return out


def kp_runs() -> list[Recording]:
    from smaexp.plants.kp_wire import KPWire, make_kp_model, transformation_weights
    from smaexp.plants.sensors import SensorParams
    from smaexp.plants.thermal import ThermalParams, WireParams
    from smaexp.plants.transformation import TransformationParams

    wp = WireParams(diameter_mm=0.381, length_mm=1200.0, resistance_ohm_per_mm=0.2 / 25.4)
    thp = ThermalParams(ambient_c=22.0, h_w_m2k=100.0, h_slope_w_m2k2=0.3, latent_heat=False)
    tr = TransformationParams(as_c=68.0, af_c=82.0, ms_c=60.0, mf_c=48.0)
    model = make_kp_model(24, (20.0, 130.0), None, transformation_weights(24, (20.0, 130.0), tr, 16.9))
    out = []
    for i, (name, d) in enumerate(DRIVES.items()):
        p = KPWire(model=model, wire=wp, thermal=thp, supply_v=(0.0, 24.0), seed=i,
                   lvdt=SensorParams(noise=0.01, quantization=0.001, offset=OFFSETS[i]))
        out.append(S.record_plant(p, d, DT, supply_v=24.0, name=name))
    return out


def bench(label: str, runs: list[Recording], repeats: int) -> None:
    times, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = fit_plant(runs[:2], runs[2:])
        times.append(time.perf_counter() - t0)
    print(f"{label}: fit of 2 x {DUR:.0f} s at {1 / DT:.0f} Hz, validated on {len(runs) - 2} runs")
    print(f"  wall time   median {statistics.median(times):.1f} s of {repeats} "
          f"({', '.join(f'{t:.1f}' for t in times)}); {res.info['nfev']} simulations")
    for kind, rows in (("train", res.train), ("validate", res.validate)):
        for s in rows:
            print(f"  {kind:<9} {s.run:<10} rms {s.rms_mm:.3f} mm ({100 * s.rms_mm / res.stroke_mm:.2f} %)"
                  f"  max {s.max_mm:.3f} mm  inside the stroke: {s.within_stroke}")
    mean = np.mean([s.rms_mm for s in res.validate])
    print(f"  mean validation rms {mean:.3f} mm = {100 * mean / res.stroke_mm:.2f} % of the "
          f"{res.stroke_mm:.2f} mm stroke")


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    fit_plant(rig_runs()[:1])     # numba's compiled code loaded (or compiled) outside the timing
    bench("synthetic spring rig, default start plant", rig_runs(), repeats)
    bench("a wire of another kind (KP hysteresis, no latent heat, h(T))", kp_runs(), repeats)


if __name__ == "__main__":
    main()
