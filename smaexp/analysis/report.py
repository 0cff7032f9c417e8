"""The comparison report's numbers and tables (thesis Ch. VI: Table 4, Fig. 32, Figs 28-31).

No plotting here (that is :mod:`smaexp.analysis.figures`) and no HTML (:mod:`smaexp.analysis.html`).

Pipeline::

    load_suite(path)            suite file -> Suite (spec entries + the metrics window)
    resolve_runs(...)           -> RunRef per entry: a stored run reused (same spec hash and
                                   seed, completed), a fresh run (session.execute), or a given id
    load_run(run_dir)           -> RunData (meta, signals, weights trajectory, model files)
    compute_report(runs, ...)   -> Report: metric rows and the tables, pure numbers
    render_markdown(report)     -> report.md text;  metric_rows_csv / metric_rows_json

Every number in a table is a :func:`smaexp.analysis.metrics.summary` or
:func:`~smaexp.analysis.metrics.error_stats` value of a run's ``signals.parquet`` (times 0.1 where
a table shows cm), so it can be recomputed from the Parquet files alone.

The suite file's format: :mod:`smaexp.analysis.suite`.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from . import metrics as M
from .suite import (MetricsWindow, fmt, RunData, RunRef, Suite, SuiteEntry, controller_label,  # noqa: F401
                    find_matching_run, load_run, load_suite, resolve_runs, test_kind)

__all__ = [
    "THESIS_TABLE4_CM", "THESIS_STEP", "COLUMNS", "MetricsWindow", "SuiteEntry", "Suite",
    "RunRef", "RunData", "Table", "Report", "load_suite", "find_matching_run",
    "resolve_runs", "load_run", "controller_label", "test_kind", "run_metrics",
    "compute_report", "render_markdown", "metric_rows_csv", "metric_rows_json",
    "kp_theta", "glomap_trajectory", "fmt",
]

#: Table 4 of the thesis: RMS and maximum tracking error of the sinusoid response, cm.
THESIS_TABLE4_CM: dict[str, dict[str, float]] = {
    "PI": {"rms_error": 0.027, "max_error": 0.1111},
    "KP model": {"rms_error": 0.0248, "max_error": 0.1083},
    "O.P. network": {"rms_error": 0.0287, "max_error": 0.1176},
}

#: What Ch. VI-B 1) says of the step responses (Fig. 32); the thesis gives no table.
THESIS_STEP: dict[str, str] = {
    "heating_rise_time": "within 1 s (all)",
    "heating_overshoot_pct": "KP model smallest",
    "cooling_settling_time": "cooling 'around over 4 s'",
}

#: The thesis's controller columns, in Table 4's order.
COLUMNS = ("PI", "KP model", "O.P. network")

_STEP_METRICS = [  # (key, label, unit)
    ("rise_time", "rise time", "s"),
    ("overshoot_pct", "overshoot", "%"),
    ("settling_time", "settling time", "s"),
    ("steady_state_error", "steady-state error", None),  # unit of the tracked channel
]


# ------------------------------------------------------------------------------------ metrics

def run_metrics(run: RunData, window: MetricsWindow) -> list[dict[str, Any]]:
    """The metric rows of one run: the tracking summary (:func:`metrics.summary`, with step
    metrics for step runs), the identification error (:func:`metrics.error_stats` of the
    ``model_error`` column against zero) if the run has one, and the (temperature,
    displacement) loop area. Each row: run_id, spec, controller, test, metric, value, unit, skip_s."""
    s = run.signals
    t = s["t"]
    test = run.test
    skip = window.skip_for(test)
    rows: list[dict[str, Any]] = []
    unit = run.tracked_unit

    def add(metric, value, u):
        v = None if value is None or (isinstance(value, float) and not math.isfinite(value)) else value
        if isinstance(v, (np.floating, np.integer)):
            v = v.item()
        rows.append({"run_id": run.run_id, "spec": run.meta.get("name"), "controller": run.label,
                     "test": test, "metric": metric, "value": v, "unit": u, "skip_s": skip})

    if run.tracks in s and "reference" in s:
        summ = M.summary(t, s["reference"], s[run.tracks], skip=skip, steps=(test == "step"),
                         band=window.band, tail=window.tail)
        unit_of = {"rms_error": unit, "max_error": unit, "mean_error": unit, "n_samples": "1",
                   "n_ignored": "1", "duration": "s", "n_steps": "1"}
        for d in ("heating", "cooling"):
            for key, _, u in _STEP_METRICS:
                unit_of[f"{d}_{key}"] = u or unit
        for k, v in summ.items():
            add(k, v, unit_of.get(k, ""))
    if "model_error" in s:
        st = M.error_stats(t, s["model_error"], np.zeros_like(t), skip=skip)
        u = run.units.get("model_error", "")
        add("identification_rms_error", st["rms_error"], u)
        add("identification_max_error", st["max_error"], u)
    if "temperature" in s and "displacement" in s:
        m = t >= (t[0] + skip if len(t) else 0.0)
        area = M.hysteresis_loop_area(s["temperature"][m], s["displacement"][m])
        add("loop_area", area, f"{run.units.get('temperature', 'degC')}*{run.units.get('displacement', 'mm')}")
    return rows


# ------------------------------------------------------------------------------------ tables

@dataclass
class Table:
    """A table for both renderers: ``header`` and ``rows`` of cell strings, a ``title``, and a
    ``note`` printed under it."""

    key: str
    title: str
    header: list[str]
    rows: list[list[str]]
    note: str = ""


@dataclass
class Report:
    name: str
    window: MetricsWindow
    runs: list[RunData]
    rows: list[dict[str, Any]]
    tables: list[Table]
    comparison: list[str]
    problems: list[str]

    def value(self, run_id: str, metric: str) -> Any:
        for r in self.rows:
            if r["run_id"] == run_id and r["metric"] == metric:
                return r["value"]
        return None


def _columns(runs: Sequence[RunData]) -> list[tuple[str, RunData | None]]:
    """Columns for a table: the thesis's three (filled if a run has that label), then others;
    duplicate labels get the run id's tail."""
    out: list[tuple[str, RunData | None]] = []
    by_label: dict[str, list[RunData]] = {}
    for r in runs:
        by_label.setdefault(r.label, []).append(r)
    for lab in COLUMNS:
        got = by_label.pop(lab, [])
        if not got:
            out.append((lab, None))
        for r in got:
            out.append((lab if len(got) == 1 else f"{lab} ({r.run_id[-6:]})", r))
    for lab, got in by_label.items():
        for r in got:
            out.append((lab if len(got) == 1 else f"{lab} ({r.run_id[-6:]})", r))
    return out


def _to_cm(v: Any, unit: str) -> Any:
    if v is None:
        return None
    return v / 10.0 if unit == "mm" else (v * 100.0 if unit == "m" else (v if unit == "cm" else None))


def _sine_table(rep_rows, runs, window) -> Table:
    cols = _columns(runs)
    header = [""] + [c for c, _ in cols]
    rows = []
    for metric, name in (("rms_error", "RMS tracking error"), ("max_error", "Maximum tracking error")):
        ours = [f"{name} (cm), ours"]
        thesis = [f"{name} (cm), thesis"]
        ours_mm = [f"{name} (mm), ours"]
        ratio = [f"{name}: ours / thesis"]
        for lab, r in cols:
            base = lab.split(" (")[0]
            th = THESIS_TABLE4_CM.get(base, {}).get(metric)
            if r is None:
                ours.append("not run")
                ours_mm.append("not run")
                ratio.append("—")
            else:
                v = _value(rep_rows, r.run_id, metric)
                cm = _to_cm(v, r.tracked_unit)
                ours.append(fmt(cm))
                ours_mm.append(fmt(v))
                ratio.append(fmt(cm / th, 3) if (cm is not None and th) else "—")
            thesis.append(fmt(th) if th is not None else "—")
        rows += [ours, thesis, ours_mm, ratio]
    note = (f"Thesis Table 4 layout. Ours: metrics.error_stats(t, reference, displacement, "
            f"skip={fmt(window.skip_s)}) on each run's signals.parquet; cm = mm / 10.")
    return Table("sinusoid", "Sinusoid response: tracking error (thesis Table 4)", header, rows, note)


def _value(rows, run_id, metric):
    for r in rows:
        if r["run_id"] == run_id and r["metric"] == metric:
            return r["value"]
    return None


def _step_table(rep_rows, runs, window) -> Table:
    cols = _columns(runs)
    header = ["", "unit"] + [c for c, _ in cols] + ["thesis (Ch. VI-B, Fig. 32)"]
    rows = []
    unit = next((r.tracked_unit for r in runs), "mm")
    for d in ("heating", "cooling"):
        for key, name, u in _STEP_METRICS:
            metric = f"{d}_{key}"
            agg = "max" if key == "overshoot_pct" else "mean"
            row = [f"{d} steps: {name} ({agg})", u or unit]
            for _, r in cols:
                row.append("not run" if r is None else fmt(_value(rep_rows, r.run_id, metric)))
            row.append(THESIS_STEP.get(metric, "—"))
            rows.append(row)
    row = ["steps in the window", "1"]
    for _, r in cols:
        row.append("not run" if r is None else fmt(_value(rep_rows, r.run_id, "n_steps")))
    rows.append(row + ["—"])
    note = (f"Ours: metrics.summary(t, reference, displacement, steps=True, skip={fmt(window.step_skip_s)}, "
            f"band={fmt(window.band)}, tail={fmt(window.tail)}): rise time 10-90 % of the commanded step, "
            f"settling into a {fmt(100 * window.band)} % band; rise and settling times and steady-state "
            f"errors are means over the steps of that direction, overshoot the maximum. The thesis "
            f"gives no step table, only the statements quoted.")
    return Table("step", "Step response (thesis Fig. 32)", header, rows, note)


def _steps_detail_table(runs, window) -> Table | None:
    """Every step of every step run (:func:`metrics.step_metrics` inside the window)."""
    header = ["run", "controller", "step at (s)", "from → to", "direction", "rise time (s)",
              "overshoot (%)", "settling time (s)", "steady-state error"]
    rows = []
    for r in runs:
        s = r.signals
        if r.tracks not in s or "reference" not in s or len(s["t"]) == 0:
            continue
        m = s["t"] >= s["t"][0] + window.step_skip_s
        for st in M.step_metrics(s["t"][m], s["reference"][m], s[r.tracks][m], band=window.band,
                                 tail=window.tail):
            rows.append([r.run_id, r.label, fmt(st.time), f"{fmt(st.from_level)} → {fmt(st.to_level)} "
                         f"{r.tracked_unit}", st.direction, fmt(st.rise_time), fmt(st.overshoot_pct),
                         fmt(st.settling_time), f"{fmt(st.steady_state_error)} {r.tracked_unit}"])
    if not rows:
        return None
    note = ("metrics.step_metrics(t, reference, displacement, band, tail) on the samples in the window; "
            "the step table above aggregates these rows (means; overshoot: maximum). — = not reached "
            "(no 90 % crossing, or not settled by the next step).")
    return Table("steps", "Step response, step by step", header, rows, note)


def _ident_table(rep_rows, runs, window) -> Table | None:
    header = ["run", "controller", "test", "model files", "RMS identification error",
              "max identification error", "unit", "model file fit_rms"]
    rows = []
    for r in runs:
        if "model_error" not in r.signals:
            continue
        models = ", ".join(f"{n} ({type(m).__name__})" for n, (m, _) in r.models.items()) or "—"
        fit = "; ".join(f"{n}: {fmt(p.get('fit_rms'))} over the last {fmt(p.get('fit_rms_window_s'))} s"
                        for n, (_, p) in r.models.items() if p.get("fit_rms") is not None) or "—"
        rows.append([r.run_id, r.label, r.test, models,
                     fmt(_value(rep_rows, r.run_id, "identification_rms_error")),
                     fmt(_value(rep_rows, r.run_id, "identification_max_error")),
                     r.units.get("model_error", ""), fit])
    if not rows:
        return None
    note = ("model_error column (the inverse model's identification error, measured minus modelled) "
            "of each adaptive run: metrics.error_stats(t, model_error, 0, skip=the run's window). "
            "model file fit_rms: the controller's own figure stored in the model file's provenance "
            "(its window, for reference; not recomputed here). "
            "The thesis shows the identification only as plots (Figs 28-30: the adaptive KP model "
            "'can follow the SMA output perfectly'), with no number.")
    return Table("identification", "Identification error of the adaptive inverse models", header, rows, note)


def _provenance_table(runs) -> Table:
    header = ["run id", "spec", "controller", "test", "seed", "spec hash", "source", "status",
              "duration (s)", "dt (s)", "overrides"]
    rows = []
    for r in runs:
        m = r.meta
        h = str(m.get("spec_hash") or "")
        rows.append([r.run_id, str(m.get("name")), r.label, r.test, str(m.get("seed")),
                     h.replace("sha256:", "")[:16], r.ref.source, str(m.get("status")),
                     fmt(m.get("duration_s")), fmt(m.get("dt_s")), " ".join(m.get("overrides") or []) or "—"])
    note = ("spec hash: sha256 of the resolved spec and of the contents of the files it names "
            "(model files, tables); first 16 hex digits, full in metrics.json. "
            "source: ran = run for this report, reused = a completed stored run with the same spec "
            "hash and seed, given = named on the command line. The hash does not cover smaexp's own "
            "code (its git commit is in each run's meta.json): use --fresh after changing the code.")
    return Table("runs", "Runs behind the numbers", header, rows, note)


def _reference_desc(run: RunData) -> str:
    ref = run.spec.get("reference") or {}
    kind = ref.get("kind", run.meta.get("reference"))
    if kind == "sine":
        return (f"sine {fmt(ref.get('offset'))} ± {fmt(ref.get('amplitude'))} {run.tracked_unit} at "
                f"{fmt(ref.get('frequency_hz'))} Hz")
    if kind == "staircase":
        return f"staircase through {', '.join(fmt(v) for v in ref.get('levels', []))} {run.tracked_unit}"
    return str(kind)


def _comparison(rep_rows, sine_runs, step_runs) -> list[str]:
    """The honest paragraph: computed ratios and rankings, then the reasons they differ."""
    out = []
    pairs = []
    for r in sine_runs:
        th = THESIS_TABLE4_CM.get(r.label)
        cm = _to_cm(_value(rep_rows, r.run_id, "rms_error"), r.tracked_unit)
        cmx = _to_cm(_value(rep_rows, r.run_id, "max_error"), r.tracked_unit)
        if th and cm is not None:
            pairs.append((r.label, cm, cmx, th))
    if pairs:
        parts = [f"{lab}: RMS {fmt(cm)} cm vs {fmt(th['rms_error'])} cm ({fmt(cm / th['rms_error'], 3)}x), "
                 f"max {fmt(cmx)} cm vs {fmt(th['max_error'])} cm ({fmt(cmx / th['max_error'], 3)}x)"
                 for lab, cm, cmx, th in pairs]
        out.append("Sinusoid, ours against Table 4: " + "; ".join(parts) + ".")
        if len(pairs) >= 2:
            ours_order = [p[0] for p in sorted(pairs, key=lambda p: p[1])]
            th_order = [p[0] for p in sorted(pairs, key=lambda p: p[3]["rms_error"])]
            same = ours_order == th_order
            out.append(f"Ranking by RMS error, best first: ours {' < '.join(ours_order)}; thesis "
                       f"{' < '.join(th_order)} — the order {'agrees' if same else 'differs'}.")
        else:
            out.append("Only one of the thesis's controllers has a sinusoid run here, so no ranking "
                       "can be compared.")
        refs = sorted({_reference_desc(r) for r in sine_runs})
        out.append("Our sinusoid reference: " + "; ".join(refs) + ".")
    for r in step_runs:
        rt = _value(rep_rows, r.run_id, "heating_rise_time")
        cs = _value(rep_rows, r.run_id, "cooling_settling_time")
        if rt is not None:
            verdict = "within" if rt <= 1.0 else "longer than"
            txt = f"Steps, {r.label}: mean heating rise time {fmt(rt)} s ({verdict} the thesis's 1 s)"
            if cs is not None:
                txt += f", mean cooling settling time {fmt(cs)} s (thesis: cooling 'around over 4 s')"
            out.append(txt + ".")
    ov = [(r.label, _value(rep_rows, r.run_id, "heating_overshoot_pct")) for r in step_runs]
    ov = [(lab, v) for lab, v in ov if v is not None]
    if len(ov) >= 2:
        best = min(v for _, v in ov)
        who = [lab for lab, v in ov if v == best]
        out.append(f"Smallest maximum heating-step overshoot: {', '.join(who)} ({fmt(best)} %); the thesis "
                   f"found the KP model's smallest. A response that never reaches its target has no "
                   f"overshoot, so read this beside the rise times and steady-state errors.")
    out.append(
        "Why the numbers differ: our plant is a simulated wire (a heat balance, eqs (30)-(33), and a "
        "phase-transformation hysteresis model with its own transformation temperatures, load and "
        "sensor noise), not the thesis's hardware rig; the thesis does not fully specify its sinusoid "
        "(amplitude, offset and period are only readable from Fig. 33), its PI gains, or over which "
        "samples Table 4 was computed; our gains were tuned on the simulated rig. Agreement in "
        "magnitude or order is therefore a plausibility check, not a reproduction, and a difference "
        "does not by itself show an error in either.")
    return out


def compute_report(runs: Sequence[RunData], window: MetricsWindow = MetricsWindow(),
                   name: str = "report") -> Report:
    """All the report's numbers and tables, from loaded runs (no I/O)."""
    rows: list[dict[str, Any]] = []
    for r in runs:
        rows.extend(run_metrics(r, window))
    sine = [r for r in runs if r.test == "sinusoid"]
    step = [r for r in runs if r.test == "step"]
    tables = [_sine_table(rows, sine, window), _step_table(rows, step, window)]
    detail = _steps_detail_table(step, window)
    if detail is not None:
        tables.append(detail)
    ident = _ident_table(rows, runs, window)
    if ident is not None:
        tables.append(ident)
    tables.append(_provenance_table(runs))
    problems = [f"{r.run_id}: {p}" for r in runs for p in r.problems]
    for r in runs:
        if r.meta.get("status") != "completed":
            problems.append(f"{r.run_id}: status {r.meta.get('status')} ({r.meta.get('reason')}); "
                            f"its numbers cover only what was recorded")
    for r in runs:
        if r.test == "other":
            problems.append(f"{r.run_id}: reference '{r.meta.get('reference')}' is neither a sinusoid "
                            f"nor a step; its metrics are in metrics.csv only")
    return Report(name=name, window=window, runs=list(runs), rows=rows, tables=tables,
                  comparison=_comparison(rows, sine, step), problems=problems)


# ------------------------------------------------------------------------------------ render

def _md_cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def markdown_table(t: Table) -> str:
    lines = ["| " + " | ".join(_md_cell(h) for h in t.header) + " |",
             "|" + "|".join("---" for _ in t.header) + "|"]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in t.rows]
    return "\n".join(lines)


def render_markdown(report: Report, figures: Sequence[tuple[str, str]] = ()) -> str:
    """report.md: the tables, the comparison, the metrics window, the figure files.
    ``figures``: (file name, title) pairs of the PNGs written beside it."""
    out = [f"# smaexp report: {report.name}", "",
           "Controllers compared as in the thesis, Ch. VI-B (Table 4, Fig. 32), on our runs.", "",
           f"**Metrics window.** {report.window.describe()}.", ""]
    for t in report.tables:
        out += [f"## {t.title}", "", markdown_table(t), ""]
        if t.note:
            out += [t.note, ""]
    out += ["## How ours compare", ""] + [p + "\n" for p in report.comparison]
    if report.problems:
        out += ["## Problems noticed", ""] + [f"- {p}" for p in report.problems] + [""]
    if figures:
        out += ["## Figures", ""] + [f"- [{title}]({name})" for name, title in figures] + [""]
    out += ["All numbers: metrics.csv / metrics.json (full precision, one row per run and metric).", ""]
    return "\n".join(out)


METRIC_FIELDS = ["run_id", "spec", "controller", "test", "metric", "value", "unit", "skip_s"]


def metric_rows_csv(rows: Iterable[Mapping[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=METRIC_FIELDS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else (repr(r[k]) if isinstance(r.get(k), float) else r[k]))
                    for k in METRIC_FIELDS})
    return buf.getvalue()


def metric_rows_json(report: Report) -> str:
    doc = {"report": report.name, "window": dict(report.window.__dict__),
           "runs": [{"run_id": r.run_id, "spec": r.meta.get("name"), "controller": r.label,
                     "test": r.test, "seed": r.meta.get("seed"), "spec_hash": r.meta.get("spec_hash"),
                     "source": r.ref.source, "path": str(r.ref.run_dir)} for r in report.runs],
           "rows": [{k: r.get(k) for k in METRIC_FIELDS} for r in report.rows]}
    return json.dumps(doc, indent=1, allow_nan=False) + "\n"


# ------------------------------------------------------------------------------------ weights

_IJ = re.compile(r"(\d+)\D+(\d+)\D*$")


def kp_theta(run: RunData) -> tuple[np.ndarray, tuple[float, float], str] | None:
    """The KP weights of a run as ``(theta (K x K, upper triangular), input_range, source)``:
    from a KP model file in ``models/`` if there is one, else from the last row of
    ``weights.parquet`` (columns named with two indices, e.g. ``theta_3_7``, 0- or 1-based)."""
    from ..models.kp import KPModel

    for name, (model, _prov) in run.models.items():
        if isinstance(model, KPModel):
            return np.asarray(model.theta_, dtype=float), tuple(map(float, model.input_range)), f"models/{name}"
    w = run.weights
    if not w:
        return None
    idx = {}
    for n in w:
        m = _IJ.search(n)
        if n != "t" and m:
            idx[n] = (int(m.group(1)), int(m.group(2)))
    if not idx:
        return None
    base = min(min(i, j) for i, j in idx.values())
    K = max(max(i, j) for i, j in idx.values()) - base + 1
    theta = np.zeros((K, K))
    for n, (i, j) in idx.items():
        a, b = sorted((i - base, j - base))
        theta[a, b] = w[n][-1]
    ctrl = run.spec.get("controller") if isinstance(run.spec.get("controller"), dict) else {}
    rng = ctrl.get("input_range_mm") or ctrl.get("input_range")
    rng = tuple(map(float, rng)) if rng else (0.0, float(K - 1))
    return theta, rng, "weights.parquet (last row)"


def glomap_trajectory(run: RunData) -> list[tuple[str, np.ndarray, np.ndarray, list[str]]]:
    """GLO-MAP coefficients over time from ``weights.parquet``, one group per model (columns
    ``c0..`` of eq. (37), ``rate_c0..`` of the rate model eq. (42)): a list of
    ``(group prefix, t, C (n_t x n_coef), names)``; empty if the run has none."""
    w = run.weights
    if not w or "t" not in w:
        return []
    groups: dict[str, list[str]] = {}
    for n in w:
        if n == "t":
            continue
        m = re.match(r"^(.*?)(\d+)$", n)
        groups.setdefault(m.group(1) if m else n, []).append(n)
    return [(g, w["t"], np.column_stack([w[n] for n in names]), names) for g, names in groups.items()]


def is_glomap_run(run: RunData) -> bool:
    from ..models.glomap import GloMapModel
    return run.label == "O.P. network" or any(isinstance(m, GloMapModel) for m, _ in run.models.values())


def is_kp_run(run: RunData) -> bool:
    from ..models.kp import KPModel
    return run.label == "KP model" or any(isinstance(m, KPModel) for m, _ in run.models.values())
