"""Tuning of the comparison suite (experiments/thesis/): every controller gets the same search.

Each candidate is a set of ``--set``-style overrides on one of the suite's specs; it is run in
memory (no run folder) on the spec's own reference, rig, seed and duration, and scored by the
RMS tracking error (mm) after a settling window (``--settle``, default 10 s), the max error
after it as a second figure. The best candidates are printed per spec; the chosen values go
into the specs by hand, with the search written in their comments and in
experiments/thesis/README.md (the tuning log).

Usage (from the repository root)::

    .venv/bin/python benchmarks/tune_suite.py pi              # PI grid, both references
    .venv/bin/python benchmarks/tune_suite.py kp              # inverse KP grid
    .venv/bin/python benchmarks/tune_suite.py glomap          # inverse GLO-MAP grid
    .venv/bin/python benchmarks/tune_suite.py identify        # re-run the identification
                                                                   # specs, refresh models/
    .venv/bin/python benchmarks/tune_suite.py score           # score the specs as they are
    .venv/bin/python benchmarks/tune_suite.py bench           # per-step cost (us), medians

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
                   seed=loaded.spec.seed)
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

# Adaptive controllers: two stages. (1) identification variants of ident_*.yaml (run in memory,
# final model saved to a temporary file); (2) the control grid over those initial models and
# the online-adaptation settings. The thesis's own values are always among the candidates.
KP_IDENT_AXES = {"controller.K": [10, 19],
                 "controller.gamma": [1.0, 10.0],
                 "controller.bounds": ["nonnegative", "eq29", "none"]}
KP_AXES = {"controller.gamma": [0.0, 1.0, 10.0, 30.0],
           "controller.bounds": ["nonnegative", "eq29"],
           "controller.adapt_range_mm": [None, [0.5, 16.5]]}

GLOMAP_IDENT_AXES = {"controller.gain": [0.3, 1.0, 10.0]}
GLOMAP_AXES = {"controller.gain": [0.0, 1.0, 10.0, 30.0],
               "controller.rate_lead_s": [0.0, 0.5],
               "controller.adapt_range_mm": [None, [0.5, 16.5]]}


def _identify_to(args):
    spec, over, path = args
    from smaexp.models.files import save_model

    ctrl = simulate(spec, over)["controller"]
    save_model(next(iter(ctrl.models().values())), path)
    return path


def search(which: str, workers: int, settle: float) -> None:
    if which == "pi":
        jobs = [(s, o) for s in ("step_pi.yaml", "sine_pi.yaml") for o in grid(s, PI_AXES)]
        run_grid(jobs, workers, settle)
        return
    ident_spec, ident_axes, axes, specs = {
        "kp": ("ident_kp.yaml", KP_IDENT_AXES, KP_AXES, ("step_kp.yaml", "sine_kp.yaml")),
        "glomap": ("ident_glomap.yaml", GLOMAP_IDENT_AXES, GLOMAP_AXES,
                   ("step_glomap.yaml", "sine_glomap.yaml"))}[which]
    with tempfile.TemporaryDirectory() as tmp:
        idents = grid(ident_spec, ident_axes)
        paths = [str(Path(tmp) / f"ident{i}.json") for i in range(len(idents))]
        with ProcessPoolExecutor(max_workers=workers) as ex:
            list(ex.map(_identify_to, [(ident_spec, o, p) for o, p in zip(idents, paths)]))
        for i, o in enumerate(idents):
            print(f"ident{i}: {ident_spec} {' '.join(o)}")
        jobs = []
        for s in specs:
            for i, p in enumerate(paths):
                extra = [f"controller.model_file={p}"]
                if which == "kp":  # the file fixes K; the spec must not contradict it
                    extra.append(f"controller.K={json.dumps(json.loads(Path(p).read_text())['hyperparameters']['K'])}")
                for o in grid(s, axes):
                    jobs.append((s, extra + o))
        run_grid(jobs, workers, settle, top=10)


def _ident_candidate(args):
    """Identify with ``ident_overrides`` on ``ident_spec``, then score the final model: its
    fixed prediction RMS (deg C) on ``fixed_spec`` (another seed), inside the adaptation
    window, and the tracking RMS (mm) of ``track_spec`` with it fixed."""
    ident_spec, ident_over, fixed_spec, track_specs, settle = args
    from smaexp.models.files import save_model

    d = simulate(ident_spec, ident_over)
    ctrl = d["controller"]
    name = next(iter(ctrl.models()))
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "m.json"
        save_model(ctrl.models()[name], f)
        fx = simulate(fixed_spec, [f"controller.model_file={f}"])
        fc = fx["controller"]
        e = fc.identification_errors()
        tracks = [score(s, [f"controller.model_file={f}", "controller.adapt=false"], settle)
                  for s in track_specs]
    e = e[np.isfinite(e)]
    pred = float(np.sqrt(np.mean(e * e))) if e.size else math.inf
    return ident_over, pred, [(t["rms"], t["max"]) for t in tracks]


def search_identification(which: str, workers: int, settle: float) -> None:
    if which == "kp":
        axes = {"controller.gamma": [0.1, 0.3, 1.0, 3.0, 10.0],
                "controller.bounds": ["nonnegative", "eq29", "none"]}
        args = ("ident_kp.yaml", "fixed_kp.yaml", ["sine_kp.yaml", "step_kp.yaml"])
    else:
        axes = {"controller.gain": [0.1, 0.3, 1.0, 3.0, 10.0]}
        args = ("ident_glomap.yaml", "fixed_glomap.yaml", ["sine_glomap.yaml", "step_glomap.yaml"])
    jobs = [(args[0], o, args[1], args[2], settle) for o in grid(args[0], axes)]
    with ProcessPoolExecutor(max_workers=workers) as ex:
        res = list(ex.map(_ident_candidate, jobs))
    res.sort(key=lambda r: r[2][0][0])
    print(f"== identification {which}: fixed-model prediction RMS (C) on {args[1]}; tracking "
          f"RMS/max (mm) with the model fixed on {', '.join(args[2])}")
    for over, pred, tr in res:
        print(f"  pred {pred:6.2f} C  " + "  ".join(f"{r:.3f}/{m:.2f}" for r, m in tr)
              + "  " + " ".join(over))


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
            for dest, make in OFFLINE_FITS.get(spec, {}).items():
                model, prov = make(out.run_dir, out.run_id)
                from smaexp.models.files import save_model
                save_model(model, SUITE / "models" / dest, provenance=prov)
                print(f"{spec}: offline fit -> models/{dest}  (fit_rms {prov['fit_rms']:.3f})")


def _window_data(run_dir: Path, heating_only: bool = False, window=(0.5, 16.5)):
    """(displacement, temperature) of a run, temperature NaN outside the adaptation window
    (and, with ``heating_only``, where the smoothed displacement is not rising > 0.2 mm/s)."""
    import pandas as pd

    df = pd.read_parquet(run_dir / "signals.parquet")
    d = df["displacement"].to_numpy()
    T = df["temperature"].to_numpy()
    keep = (d > window[0]) & (d < window[1])
    if heating_only:
        dt = float(np.median(np.diff(df["t"].to_numpy())))
        sm = pd.Series(d).rolling(int(round(0.2 / dt)), center=True, min_periods=1).mean()
        keep &= np.gradient(sm.to_numpy(), dt) > 0.2
    return d, np.where(keep, T, np.nan)


def _kp_ls(K: int):
    """Offline bounded least squares (eq. 18, bounds eq. 29, ridge 1) of the inverse KP model
    on an identification run's (displacement, temperature), inside the adaptation window."""
    def make(run_dir, run_id):
        from smaexp.models.kp import KPModel

        d, T = _window_data(run_dir)
        m = KPModel(K=K, input_range=(0.0, 18.0)).fit(d[::5], T[::5], bounds="eq29", ridge=1.0)
        return m, {"source_runs": [run_id], "input_column": "displacement",
                   "output_column": "temperature", "method": "offline", "bounds": "eq29",
                   "ridge": 1.0, "samples": "every 5th, displacement in (0.5, 16.5) mm",
                   "fit_rms": m.fit_rms_}
    return make


def _glomap_ls_heating(run_dir, run_id):
    """Offline least squares of g11 (eq. 41) on the heating-branch samples of a run."""
    from smaexp.models.glomap import GloMapModel

    d, T = _window_data(run_dir, heating_only=True)
    g = GloMapModel(n_elements=1, degree=3, input_range=(0.0, 15.0), thesis_form=True)
    g.fit(d[::5], T[::5])
    return g, {"source_runs": [run_id], "input_column": "displacement",
               "output_column": "temperature", "method": "offline",
               "samples": "every 5th, displacement in (0.5, 16.5) mm and rising > 0.2 mm/s",
               "fit_rms": g.fit_rms_}


OFFLINE_FITS = {
    "ident_kp_eq29.yaml": {"inverse_kp_ls_k10.json": _kp_ls(10),
                           "inverse_kp_ls_k19.json": _kp_ls(19)},
    "ident_glomap.yaml": {"inverse_glomap_ls_heating.json": _glomap_ls_heating},
}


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
    ap.add_argument("what", choices=["pi", "kp", "glomap", "ident-kp", "ident-glomap",
                                     "identify", "score", "bench"])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--settle", type=float, default=10.0)
    a = ap.parse_args()
    if a.what in ("pi", "kp", "glomap"):
        search(a.what, a.jobs, a.settle)
    elif a.what.startswith("ident-"):
        search_identification(a.what[6:], a.jobs, a.settle)
    elif a.what == "identify":
        identify()
    elif a.what == "score":
        score_suite(a.settle)
    else:
        bench()


if __name__ == "__main__":
    main()
