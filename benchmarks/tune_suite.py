"""Tuning of the comparison suite (experiments/thesis/): every controller gets the same search.

Every search is a set of sweeps (``smaexp sweep``; :mod:`smaexp.sweep`): each candidate is a
normal run of one of the suite's specs with ``--set``-style overrides (same reference, rig,
seed and duration as the spec), stored under ``--data`` (default ``data/tuning``), and scored
by the RMS tracking error (mm) after a settling window (``--settle``, default 10 s:
``smaexp sweep --skip 10``), the max error after it as a second figure. Each sweep's command
line is printed before it runs, so any one can be repeated by hand; a repeated search reuses
the runs it already has (same spec hash and seed). The chosen values go into the specs by
hand, with the search written in their comments and in experiments/thesis/README.md (the
tuning log).

Usage (from the repository root)::

    .venv/bin/python benchmarks/tune_suite.py pi              # PI grid, both references
    .venv/bin/python benchmarks/tune_suite.py kp              # inverse KP grid (two stages)
    .venv/bin/python benchmarks/tune_suite.py glomap          # inverse GLO-MAP grid (two stages)
    .venv/bin/python benchmarks/tune_suite.py ident-kp        # identification settings, scored
    .venv/bin/python benchmarks/tune_suite.py ident-glomap    #   by the fixed model's prediction
    .venv/bin/python benchmarks/tune_suite.py identify        # re-run the identification
                                                              # specs, refresh models/
    .venv/bin/python benchmarks/tune_suite.py score           # score the specs as they are
    .venv/bin/python benchmarks/tune_suite.py bench           # per-step cost (us), medians

``--jobs N`` local processes (default 2, the machine's cores) or ``--dask ADDRESS``.
The PI search, for example, is exactly::

    smaexp sweep experiments/thesis/step_pi.yaml --grid controller.kp=0.5,1.0,2.0,4.0,8.0,16.0 \
        --grid controller.ki=1.0,2.0,5.0,10.0,20.0,40.0 --grid controller.kd=0.0,0.2 \
        --skip 10 -j 2 --data data/tuning --top 8
    smaexp sweep experiments/thesis/sine_pi.yaml   (the same grid)

The adaptive searches chain sweeps: the identification variants first (each run leaves its
model in ``models/`` of its run folder), then the control grid with ``controller.model_file``
over those models as one more ``--grid`` axis (for KP one sweep per K, which the model file
fixes and the spec must repeat: ``--set controller.K=...``).
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "experiments" / "thesis"
sys.path.insert(0, str(ROOT))

from smaexp.spec import load_spec  # noqa: E402
from smaexp.sweep import plan_sweep, run_sweep, sorted_rows  # noqa: E402


# -- the searches -----------------------------------------------------------------------------------

PI_AXES = {"controller.kp": [0.5, 1.0, 2.0, 4.0, 8.0, 16.0],
           "controller.ki": [1.0, 2.0, 5.0, 10.0, 20.0, 40.0],
           "controller.kd": [0.0, 0.2]}

TEMP_PID_AXES = {"controller.temp_pid.kp": [0.1, 0.3, 1.0],
                 "controller.temp_pid.ki": [0.1, 0.5, 2.0]}

# Adaptive controllers: two stages. (1) identification variants of ident_*.yaml (each run
# leaves its final model in its run folder), (2) the control grid over those initial models and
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

ADAPTIVE = {  # ident spec, its axes, the control axes, the specs tuned, the model the ident run leaves
    "kp": ("ident_kp.yaml", KP_IDENT_AXES, KP_AXES, ("step_kp.yaml", "sine_kp.yaml"), "inverse_kp"),
    "glomap": ("ident_glomap.yaml", GLOMAP_IDENT_AXES, GLOMAP_AXES, ("step_glomap.yaml", "sine_glomap.yaml"),
               "inverse_glomap"),
}

IDENT_SEARCH = {  # ident spec, its axes, the fixed-model spec (another seed), the tracking specs
    "kp": ("ident_kp.yaml", {"controller.gamma": [0.1, 0.3, 1.0, 3.0, 10.0],
                             "controller.bounds": ["nonnegative", "eq29", "none"]},
           "fixed_kp.yaml", ("sine_kp.yaml", "step_kp.yaml")),
    "glomap": ("ident_glomap.yaml", {"controller.gain": [0.1, 0.3, 1.0, 3.0, 10.0]},
               "fixed_glomap.yaml", ("sine_glomap.yaml", "step_glomap.yaml")),
}


def grid_items(axes: dict[str, list]) -> list[str]:
    """``--grid`` items of a search's axes: each value as ``--set`` reads it (JSON is YAML)."""
    return [f"{k}=" + ",".join(v if isinstance(v, str) else json.dumps(v) for v in vals)
            for k, vals in axes.items()]


def sweep(spec: str, axes: dict[str, list], args, fixed: list[str] = (), top: int = 8):
    """One sweep of a suite spec, its command line printed first; returns its table (pandas)."""
    items = grid_items(axes)
    cmd = ["smaexp", "sweep", str((SUITE / spec).relative_to(ROOT))]
    cmd += [a for f in fixed for a in ("--set", f)] + [a for it in items for a in ("--grid", it)]
    cmd += ["--skip", f"{args.settle:g}", "--data", str(args.data)]
    cmd += ["--dask", args.dask] if args.dask else ["-j", str(args.jobs)]
    print("\n$ " + shlex.join(cmd))
    plan = plan_sweep(SUITE / spec, items, fixed=list(fixed), data_root=args.data, skip_s=args.settle,
                      remote=bool(args.dask))
    res = run_sweep(plan, args.data, jobs=args.jobs, dask=args.dask)
    c = res.counts
    unit = next((u for u in res.table.get("unit", []) if isinstance(u, str)), "")  # mm; C when identifying
    print(f"== {spec}: {c['points']} candidates ({c['ran']} ran, {c['reused']} reused, "
          f"{c['not_completed']} not completed) in {res.wall_s:.0f} s; best {top} by RMS after "
          f"{args.settle:g} s ({unit})")
    names = [a.name for a in plan.axes]
    for _, r in sorted_rows(res.table, "rms_error").head(top).iterrows():
        what = " ".join(f"{n}={_short(r[n])}" for n in names) + ("" if r["status"] == "completed" else f" ({r['status']})")
        print(f"  rms {r.get('rms_error', math.nan):.4f}  max {r.get('max_error', math.nan):.3f}  {what}")
    return res.table


def _short(v) -> str:
    """A table cell for a printout: a model file by its run id (the run's folder name)."""
    s = str(v)
    return Path(s).parts[-3] if s.endswith(".json") and "/runs/" in s else s


def model_files(table, data: Path, model: str) -> list[str]:
    """The models the identification runs of ``table`` left (completed runs only)."""
    out = []
    for _, r in table.iterrows():
        if r["status"] != "completed":
            continue
        meta = json.loads((data / "runs" / r["run_id"] / "meta.json").read_text())
        out.append(str((data / "runs" / r["run_id"] / meta["artifacts"][model]).resolve()))
    return out


def search_pi(args) -> None:
    for spec in ("step_pi.yaml", "sine_pi.yaml"):
        sweep(spec, PI_AXES, args)


def search_adaptive(which: str, args) -> None:
    ident_spec, ident_axes, axes, specs, model = ADAPTIVE[which]
    idents = sweep(ident_spec, ident_axes, args, top=len(ident_axes) * 10)
    files = model_files(idents, args.data, model)
    for spec in specs:
        if which == "kp":  # the file fixes K; the spec must say the same K: one sweep per K
            for K in sorted({json.loads(Path(f).read_text())["hyperparameters"]["K"] for f in files}):
                mine = [f for f in files if json.loads(Path(f).read_text())["hyperparameters"]["K"] == K]
                sweep(spec, {"controller.model_file": mine, **axes}, args, fixed=[f"controller.K={K}"], top=10)
        else:
            sweep(spec, {"controller.model_file": files, **axes}, args, top=10)


def search_identification(which: str, args) -> None:
    """Identification settings scored by what the identified model does: its prediction RMS
    (deg C; the a-priori ``model_error`` channel) on ``fixed_spec``'s fresh run (another
    seed), and the tracking RMS / max (mm) of the tracking specs with the model fixed."""
    ident_spec, axes, fixed_spec, track_specs = IDENT_SEARCH[which]
    idents = sweep(ident_spec, axes, args, top=len(axes) * 15)
    model = ADAPTIVE[which][4]
    files = model_files(idents, args.data, model)
    fixed = sweep(fixed_spec, {"controller.model_file": files}, args, top=0)
    tracks = [sweep(s, {"controller.model_file": files}, args, fixed=["controller.adapt=false"], top=0)
              for s in track_specs]
    pred = {}
    for _, r in fixed.iterrows():
        e = _column(args.data, r["run_id"], "model_error") if r["status"] == "completed" else np.array([])
        e = e[np.isfinite(e)]
        pred[r["controller.model_file"]] = float(np.sqrt(np.mean(e * e))) if e.size else math.inf
    over = {f: r for f, (_, r) in zip(files, idents[idents["status"] == "completed"].iterrows())}
    rows = []
    for f in files:
        tr = [t.set_index("controller.model_file").loc[f] for t in tracks]
        rows.append((pred[f], [(t["rms_error"], t["max_error"]) for t in tr],
                     " ".join(f"{k}={over[f][k]}" for k in axes)))
    rows.sort(key=lambda x: x[1][0][0])
    print(f"\n== identification {which}: fixed-model prediction RMS (C) on {fixed_spec}; tracking "
          f"RMS/max (mm) with the model fixed on {', '.join(track_specs)}")
    for p, tr, what in rows:
        print(f"  pred {p:6.2f} C  " + "  ".join(f"{r:.3f}/{m:.2f}" for r, m in tr) + "  " + what)


def _column(data: Path, run_id: str, name: str) -> np.ndarray:
    import pyarrow.parquet as pq
    return pq.read_table(data / "runs" / run_id / "signals.parquet", columns=[name]).column(0).to_numpy()


def score_suite(args) -> None:
    """The specs as they are: one-point sweeps (stored, so a repeat reuses them)."""
    for spec in ("step_pi.yaml", "step_kp.yaml", "step_glomap.yaml", "sine_pi.yaml",
                 "sine_kp.yaml", "sine_glomap.yaml"):
        sweep(spec, {}, args, top=1)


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
    ap.add_argument("--jobs", type=int, default=2, help="local worker processes")
    ap.add_argument("--dask", default=None, help="run the sweeps on this Dask scheduler instead")
    ap.add_argument("--settle", type=float, default=10.0, help="score after this many seconds")
    ap.add_argument("--data", type=Path, default=Path("data/tuning"), help="where the runs go")
    a = ap.parse_args()
    if a.what == "pi":
        search_pi(a)
    elif a.what in ("kp", "glomap"):
        search_adaptive(a.what, a)
    elif a.what.startswith("ident-"):
        search_identification(a.what[6:], a)
    elif a.what == "identify":
        identify()
    elif a.what == "score":
        score_suite(a)
    else:
        bench()


if __name__ == "__main__":
    main()
