"""Tuning of the comparison suite (experiments/thesis/): every controller gets the same search.

Each candidate is a set of ``--set``-style overrides on one of the suite's specs; it is run in
memory (no run folder) on the spec's own reference, rig, seed and duration, and scored by the
RMS tracking error (mm) after a settling window (``--settle``, default 10 s), the max error
after it as a second figure. The best candidates are printed per spec; the chosen values go
into the specs by hand, with the search written in their comments and in
experiments/thesis/README.md (the tuning log).

Usage (from the repository root)::

    /work/venv/bin/python benchmarks/tune_suite.py pi              # PI grid, both references
    /work/venv/bin/python benchmarks/tune_suite.py kp              # inverse KP grid
    /work/venv/bin/python benchmarks/tune_suite.py glomap          # inverse GLO-MAP grid
    /work/venv/bin/python benchmarks/tune_suite.py identify        # re-run the identification
                                                                   # specs, refresh models/
    /work/venv/bin/python benchmarks/tune_suite.py score           # score the specs as they are
    /work/venv/bin/python benchmarks/tune_suite.py bench           # per-step cost (us), medians

Grids run in parallel over ``--jobs`` processes (default 2, the machine's cores).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import shutil
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "experiments" / "thesis"
sys.path.insert(0, str(ROOT))

from smaexp.build import build  # noqa: E402
from smaexp.run.runner import run_loop  # noqa: E402
from smaexp.spec import load_spec  # noqa: E402


class MemorySink:
    """Keeps the blocks in memory (the tuning never writes run folders)."""

    def __init__(self) -> None:
        self.blocks: list[dict] = []

    def open(self, run_id, channels, meta) -> None:
        pass

    def write(self, block) -> None:
        self.blocks.append({k: np.asarray(v) for k, v in block.items()})

    def close(self, status) -> None:
        pass

    def column(self, name: str) -> np.ndarray:
        return np.concatenate([b[name] for b in self.blocks])


def simulate(spec: str, overrides: list[str]) -> dict[str, np.ndarray]:
    loaded = load_spec(SUITE / spec if not Path(spec).is_absolute() else spec, overrides)
    built = build(loaded)
    sink = MemorySink()
    res = run_loop(reference=built.reference_values, dt=loaded.spec.dt, plant=built.plant,
                   controller=built.controller, safety=built.safety, sinks=[sink],
                   channels=built.channels, seed=loaded.spec.seed)
    out = {name: sink.column(name) for name in ("t", "reference", built.tracks)}
    out["tracks"] = built.tracks
    out["status"] = res.status
    out["controller"] = built.controller
    return out


def score(spec: str, overrides: list[str], settle: float = 10.0) -> dict:
    """RMS and max tracking error (reference unit) after ``settle`` seconds."""
    try:
        d = simulate(spec, overrides)
    except Exception as exc:  # a candidate that does not build scores inf
        return {"spec": spec, "set": overrides, "rms": math.inf, "max": math.inf,
                "status": f"error: {exc}"}
    t, r, y = d["t"], d["reference"], d[d["tracks"]]
    m = (t >= settle) & np.isfinite(y)
    e = r[m] - y[m]
    rms = float(np.sqrt(np.mean(e * e))) if e.size else math.inf
    mx = float(np.max(np.abs(e))) if e.size else math.inf
    if d["status"] != "completed":
        rms = mx = math.inf
    return {"spec": spec, "set": overrides, "rms": rms, "max": mx, "status": d["status"]}


def grid(spec: str, axes: dict[str, list], fixed: list[str] | None = None) -> list[list[str]]:
    keys = list(axes)
    out = []
    for vals in itertools.product(*(axes[k] for k in keys)):
        out.append(list(fixed or []) + [f"{k}={json.dumps(v) if not isinstance(v, str) else v}"
                                        for k, v in zip(keys, vals)])
    return out


def run_grid(jobs: list[tuple[str, list[str]]], workers: int, settle: float, top: int = 8):
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as ex:
        results = list(ex.map(_score_star, [(s, o, settle) for s, o in jobs]))
    by_spec: dict[str, list[dict]] = {}
    for r in results:
        by_spec.setdefault(r["spec"], []).append(r)
    for spec, rs in by_spec.items():
        rs.sort(key=lambda r: r["rms"])
        print(f"\n== {spec}: {len(rs)} candidates, best {top} by RMS after {settle:g} s (mm)")
        for r in rs[:top]:
            print(f"  rms {r['rms']:.4f}  max {r['max']:.3f}  {' '.join(r['set'])}")
    print(f"\n({len(jobs)} runs in {time.perf_counter() - t0:.0f} s)")
    return by_spec


def _score_star(args):
    return score(*args)


# -- the searches -----------------------------------------------------------------------------------

PI_AXES = {"controller.kp": [0.5, 1.0, 2.0, 4.0, 8.0, 16.0],
           "controller.ki": [1.0, 2.0, 5.0, 10.0, 20.0, 40.0],
           "controller.kd": [0.0, 0.2]}

TEMP_PID_AXES = {"controller.temp_pid.kp": [0.1, 0.3, 1.0],
                 "controller.temp_pid.ki": [0.1, 0.5, 2.0]}

KP_AXES = {"controller.gamma": [0.0, 3.0, 10.0, 30.0],
           "controller.bounds": ["nonnegative", "eq29", "none"],
           **TEMP_PID_AXES}

GLOMAP_AXES = {"controller.gain": [0.0, 3.0, 10.0, 30.0],
               "controller.rate_lead_s": [0.0, 0.5],
               **TEMP_PID_AXES}


def search(which: str, workers: int, settle: float) -> None:
    specs = {"pi": ("step_pi.yaml", "sine_pi.yaml"), "kp": ("step_kp.yaml", "sine_kp.yaml"),
             "glomap": ("step_glomap.yaml", "sine_glomap.yaml")}[which]
    axes = {"pi": PI_AXES, "kp": KP_AXES, "glomap": GLOMAP_AXES}[which]
    jobs = [(s, o) for s in specs for o in grid(s, axes)]
    run_grid(jobs, workers, settle)


def score_suite(settle: float) -> None:
    for spec in ("step_pi.yaml", "step_kp.yaml", "step_glomap.yaml", "sine_pi.yaml",
                 "sine_kp.yaml", "sine_glomap.yaml"):
        r = score(spec, [], settle)
        print(f"{spec:20s} rms {r['rms']:.4f} mm  max {r['max']:.3f} mm  ({r['status']})")


def identify() -> None:
    """Run the identification specs through the normal run path and copy their models into
    experiments/thesis/models/ (what the fixed-model and adaptive specs start from)."""
    from smaexp.run.session import execute

    (SUITE / "models").mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for spec, copies in IDENTIFICATIONS:
            out = execute(load_spec(SUITE / spec), tmp)
            art = out.meta["artifacts"] or {}
            for stem, dest in copies.items():
                shutil.copyfile(out.run_dir / art[stem], SUITE / "models" / dest)
                prov = json.loads((SUITE / "models" / dest).read_text())["provenance"]
                print(f"{spec}: {stem} -> models/{dest}  (fit_rms {prov.get('fit_rms')})")


IDENTIFICATIONS = [
    ("ident_kp.yaml", {"inverse_kp": "inverse_kp_vi_a.json"}),
    ("ident_kp_eq29.yaml", {"inverse_kp": "inverse_kp_eq29.json"}),
    ("ident_glomap.yaml", {"inverse_glomap": "inverse_glomap.json",
                           "inverse_glomap_rate": "inverse_glomap_rate.json"}),
]


def bench() -> None:
    """Per-step cost of the inverse controllers' ``step`` (us), median of repeats."""
    from smaexp.control.inverse import InverseGloMapController, InverseKPController
    from smaexp.models.glomap import GloMapModel
    from smaexp.models.kp import KPModel

    n, reps = 20_000, 7
    meas = [{"displacement": 8 + 6 * math.sin(1e-3 * k), "temperature": 65 + 10 * math.sin(1e-3 * k + 0.3)}
            for k in range(n)]
    ref = [8 + 5 * math.sin(1.1e-3 * k) for k in range(n)]

    def kp():
        return InverseKPController(KPModel(K=10, input_range=(0.0, 18.0)), bounds="eq29")

    def glo():
        return InverseGloMapController(
            GloMapModel(1, 3, (0.0, 15.0), True),
            rate_model=GloMapModel(1, 3, (-100.0, 100.0), True))

    for name, make in (("inverse_kp (K=10)", kp), ("inverse_glomap (+rate)", glo)):
        times = []
        for _ in range(reps):
            c = make()
            step = c.step
            t0 = time.perf_counter()
            for k in range(n):
                step(k * 1e-3, ref[k], meas[k], 1e-3)
            times.append((time.perf_counter() - t0) / n * 1e6)
        print(f"{name:26s} {statistics.median(times):6.2f} us/step (median of {reps})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=["pi", "kp", "glomap", "identify", "score", "bench"])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--settle", type=float, default=10.0)
    a = ap.parse_args()
    if a.what in ("pi", "kp", "glomap"):
        search(a.what, a.jobs, a.settle)
    elif a.what == "identify":
        identify()
    elif a.what == "score":
        score_suite(a.settle)
    else:
        bench()


if __name__ == "__main__":
    main()
