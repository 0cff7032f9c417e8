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

Suite file (YAML)::

    name: thesis                    # report name
    description: ...
    metrics:                        # the metrics window, stated in the report
      skip_s: 10.0                  # sinusoid runs: drop samples before t0 + skip_s (s)
      step_skip_s: 0.0              # step runs: the same for staircase references (s)
      band: 0.02                    # settling band, fraction of the step size
      tail: 0.2                     # fraction of a step's interval averaged for the SS error
    runs:                           # spec files, relative to the suite file
      - sine_pi.yaml                # shorthand
      - spec: step_pi.yaml
        set: [duration=60]          # overrides for this entry (``--set`` applies to all)
        label: PI                   # table column (default: from the controller kind)

A spec file may be given instead of a suite (a one-entry suite with the default window).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ..errors import DataFileError, ModelFileError, SpecError, UsageError
from . import metrics as M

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


def fmt(v: Any, digits: int = 4) -> str:
    """A table cell: ``digits`` significant digits, an em dash for a missing or non-finite value."""
    if v is None:
        return "—"
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    if not math.isfinite(x):
        return "—"
    return f"{x:.{digits}g}"


# ------------------------------------------------------------------------------------ suite

@dataclass(frozen=True)
class MetricsWindow:
    """Which samples the metrics use (stated in the report).

    ``skip_s`` (s, >= 0): sinusoid runs drop samples before ``t[0] + skip_s`` (the first
    period, while a controller or an adaptive law settles); ``step_skip_s`` the same for step
    runs; ``band`` settling band (fraction of the step size, (0, 1)); ``tail`` fraction of each
    step's interval averaged for the steady-state error ((0, 1]).
    """

    skip_s: float = 10.0
    step_skip_s: float = 0.0
    band: float = 0.02
    tail: float = 0.2

    def skip_for(self, test: str) -> float:
        return self.step_skip_s if test == "step" else self.skip_s

    def describe(self) -> str:
        return (f"sinusoid and identification runs: samples from t = {fmt(self.skip_s)} s on (the first "
                f"{fmt(self.skip_s)} s skipped); step runs: from t = {fmt(self.step_skip_s)} s on; "
                f"settling band {fmt(100 * self.band)} % of the step; steady-state error = mean "
                f"of reference minus response over the last {fmt(100 * self.tail)} % of each step")


@dataclass(frozen=True)
class SuiteEntry:
    spec: Path
    overrides: tuple[str, ...] = ()
    label: str | None = None


@dataclass(frozen=True)
class Suite:
    name: str
    path: Path | None
    entries: tuple[SuiteEntry, ...]
    window: MetricsWindow = MetricsWindow()
    description: str = ""


def _window_from(raw: Any, file: str, base: MetricsWindow = MetricsWindow()) -> MetricsWindow:
    if raw is None:
        return base
    if not isinstance(raw, dict):
        raise SpecError("expected a mapping (skip_s, step_skip_s, band, tail)", file=file, key="metrics")
    known = {"skip_s", "step_skip_s", "band", "tail"}
    for k in raw:
        if k not in known:
            raise SpecError(f"unknown key; expected one of {', '.join(sorted(known))}", file=file,
                            key=f"metrics.{k}")
    vals = {}
    for k, v in raw.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SpecError(f"expected a number, got {v!r}", file=file, key=f"metrics.{k}")
        vals[k] = float(v)
    w = MetricsWindow(**{**base.__dict__, **vals})
    checks = [(w.skip_s >= 0, "skip_s", "a number of seconds >= 0"),
              (w.step_skip_s >= 0, "step_skip_s", "a number of seconds >= 0"),
              (0 < w.band < 1, "band", "a fraction in (0, 1)"),
              (0 < w.tail <= 1, "tail", "a fraction in (0, 1]")]
    for ok, k, what in checks:
        if not ok:
            raise SpecError(f"expected {what}, got {getattr(w, k)!r}", file=file, key=f"metrics.{k}")
    return w


def load_suite(path: str | os.PathLike) -> Suite:
    """Read a suite file (see the module docstring), or a spec file as a one-entry suite.

    Spec paths are resolved relative to the suite file and must exist. Raises
    :class:`~smaexp.errors.SpecError` naming the file, line and key on any problem.
    """
    from ..spec.yamlfile import parse_yaml, read_spec_text

    path = Path(path)
    file = str(path)
    data, lines = parse_yaml(read_spec_text(path), file)
    if not isinstance(data, dict):
        raise SpecError("expected a suite (a mapping with 'runs') or a spec", file=file, line=1)
    if "runs" not in data:
        if "controller" in data and "reference" in data:  # a spec: a one-entry suite
            return Suite(name=str(data.get("name") or path.stem), path=path,
                         entries=(SuiteEntry(spec=path),), description=str(data.get("description", "")))
        raise SpecError("missing key (expected a list of spec files)", file=file, line=1, key="runs")
    allowed = {"name", "description", "metrics", "runs"}
    for k in data:
        if k not in allowed:
            raise SpecError(f"unknown key; expected one of {', '.join(sorted(allowed))}", file=file,
                            line=lines.get((k,)), key=str(k))
    runs = data["runs"]
    if not isinstance(runs, list) or not runs:
        raise SpecError("expected a non-empty list of spec files", file=file,
                        line=lines.get(("runs",)), key="runs")
    entries = []
    for i, item in enumerate(runs):
        key = f"runs[{i}]"
        line = lines.get(("runs", i))
        if isinstance(item, str):
            item = {"spec": item}
        if not isinstance(item, dict) or "spec" not in item:
            raise SpecError("expected a spec file name or a mapping with 'spec' (and optional 'set', "
                            "'label')", file=file, line=line, key=key)
        extra = set(item) - {"spec", "set", "label"}
        if extra:
            raise SpecError(f"unknown key {sorted(extra)[0]!r}; expected spec, set, label", file=file,
                            line=line, key=key)
        sets = item.get("set") or []
        if isinstance(sets, str):
            sets = [sets]
        if not isinstance(sets, list) or not all(isinstance(s, str) and "=" in s for s in sets):
            raise SpecError("expected a list of key.path=value overrides", file=file, line=line,
                            key=f"{key}.set")
        spec = Path(str(item["spec"])).expanduser()
        if not spec.is_absolute():
            spec = path.parent / spec
        if not spec.is_file():
            raise SpecError(f"spec file not found: {spec}", file=file, line=line, key=f"{key}.spec")
        label = item.get("label")
        entries.append(SuiteEntry(spec=spec, overrides=tuple(sets),
                                  label=None if label is None else str(label)))
    return Suite(name=str(data.get("name") or path.stem), path=path, entries=tuple(entries),
                 window=_window_from(data.get("metrics"), file), description=str(data.get("description", "")))


# ------------------------------------------------------------------------------------ runs

@dataclass
class RunRef:
    """One run behind the report: where it is and how it got there (``ran``, ``reused``, ``given``)."""

    run_id: str
    run_dir: Path
    source: str
    label: str | None = None


def find_matching_run(data_root: str | os.PathLike, spec_hash: str, seed: int) -> Path | None:
    """The latest completed run with this seed and spec hash (:func:`smaexp.run.provenance.spec_hash`:
    the resolved spec and the contents of the files it names)."""
    from ..run import store

    best = None
    for meta in store.list_runs(data_root):
        if meta.get("status") != "completed" or meta.get("seed") != seed:
            continue
        d = Path(meta["path"])
        if meta.get("spec_hash") == spec_hash and (d / store.SIGNALS).exists():
            best = d  # list_runs is oldest first: keep the latest
    return best


def resolve_runs(items: Sequence[str], data_root: str | os.PathLike, *, overrides: Sequence[str] = (),
                 fresh: bool = False, on_event: Callable[[str, str, str], None] | None = None) -> tuple[list[RunRef], Suite | None]:
    """Turn command-line items (suite files, spec files, run ids) into runs, running what is missing.

    A ``.yaml``/``.yml`` item that exists is a suite (or a spec); anything else is a run id
    (see :func:`smaexp.run.store.find_run`). ``overrides`` (``key=value``) apply to every spec of
    a suite after the entry's own. ``on_event(kind, name, run_id)`` is told of each run as it is
    ``reused``, ``running`` (before it starts), ``ran`` or ``given``. ``fresh=True`` runs every
    suite spec anew (no reuse; e.g. after the plant's code changed, which the spec hash does
    not capture). Returns the runs and the
    first suite (whose metrics window the report uses), or None.
    """
    from ..run import provenance, store
    from ..run.session import execute
    from ..spec import load_spec

    refs: list[RunRef] = []
    first_suite: Suite | None = None
    tell = on_event or (lambda *a: None)
    for item in items:
        p = Path(item)
        if p.suffix.lower() in (".yaml", ".yml") and p.exists():
            suite = load_suite(p)
            first_suite = first_suite or suite
            for entry in suite.entries:
                loaded = load_spec(entry.spec, list(entry.overrides) + list(overrides))
                found = None if fresh else find_matching_run(
                    data_root, provenance.spec_hash(loaded), loaded.spec.seed)
                if found is not None:
                    refs.append(RunRef(found.name, found, "reused", entry.label))
                    tell("reused", loaded.spec.name, found.name)
                    continue
                tell("running", loaded.spec.name, "")
                out = execute(loaded, data_root)
                if out.meta.get("status") != "completed":
                    raise DataFileError(f"run {out.run_id} of {entry.spec} ended {out.meta.get('status')}"
                                        f" ({out.meta.get('reason')}); the report needs completed runs",
                                        file=str(out.run_dir))
                refs.append(RunRef(out.run_id, out.run_dir, "ran", entry.label))
                tell("ran", loaded.spec.name, out.run_id)
        elif p.suffix.lower() in (".yaml", ".yml") and not (p.is_dir() and (p / store.META).exists()):
            raise UsageError(f"suite or spec file not found: {item}")
        else:
            d = store.find_run(data_root, item)
            refs.append(RunRef(d.name, d, "given"))
            tell("given", item, d.name)
    if not refs:
        raise UsageError("nothing to report: give a suite file, spec files or run ids")
    return refs, first_suite


@dataclass
class RunData:
    """A stored run, read: ``signals`` (column -> float64 array), ``units`` (column -> unit),
    ``weights`` (column -> array, from ``weights.parquet``, or None), ``models`` (file name ->
    (model, provenance) from ``models/*.json``), ``spec`` (the resolved spec as a dict)."""

    ref: RunRef
    meta: dict
    signals: dict[str, np.ndarray]
    units: dict[str, str]
    spec: dict
    weights: dict[str, np.ndarray] | None = None
    weight_units: dict[str, str] = field(default_factory=dict)
    models: dict[str, tuple[Any, dict]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    @property
    def run_id(self) -> str:
        return self.ref.run_id

    @property
    def tracks(self) -> str:
        return self.meta.get("tracks") or "displacement"

    @property
    def tracked_unit(self) -> str:
        return self.units.get(self.tracks, "")

    @property
    def test(self) -> str:
        return test_kind(self.meta)

    @property
    def label(self) -> str:
        return self.ref.label or controller_label(self.meta)


def load_run(ref: RunRef) -> RunData:
    """Read a run folder: meta, the dataset, the weights trajectory and the model files.

    A missing or corrupt dataset is a :class:`~smaexp.errors.DataFileError`; an unreadable
    weights file or model file is noted in ``problems`` (the report states it) and skipped.
    """
    import pyarrow.parquet as pq
    import yaml

    from ..models.files import load_model
    from ..run import store

    d = Path(ref.run_dir)
    meta = store.read_meta(d)
    table = store.read_signals_table(d)
    units = store.channel_units(table)
    signals = {n: table.column(n).to_numpy().astype(np.float64, copy=False) for n in table.column_names}
    if "t" not in signals:
        raise DataFileError("dataset has no 't' column", file=str(d / store.SIGNALS))
    try:
        spec = yaml.safe_load((d / store.SPEC).read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError):
        spec = {}
    run = RunData(ref=ref, meta=meta, signals=signals, units=units, spec=spec if isinstance(spec, dict) else {})
    wpath = d / "weights.parquet"
    if wpath.exists():
        try:
            wt = pq.read_table(wpath)
            run.weights = {n: np.asarray(wt.column(n).to_numpy(zero_copy_only=False), dtype=np.float64)
                           for n in wt.column_names}
            run.weight_units = store.channel_units(wt)
        except Exception as exc:  # noqa: BLE001 - any unreadable file: noted, not fatal
            run.problems.append(f"{wpath.name} unreadable ({str(exc).splitlines()[0]})")
    mdir = d / "models"
    # only the models the run's controller made (meta.json artifacts), not files put there later
    # (e.g. by `smaexp fit` on this run)
    made = {Path(str(p)).name for p in (run.meta.get("artifacts") or {}).values()
            if str(p).startswith("models/")}
    if mdir.is_dir() and made:
        for f in sorted(p for p in mdir.glob("*.json") if p.name in made):
            try:
                run.models[f.name] = load_model(f)
            except ModelFileError as exc:
                run.problems.append(str(exc))
    return run


def controller_label(meta: Mapping[str, Any]) -> str:
    """The thesis's column for a run's controller: ``PI`` (PID position control), ``KP model``
    (adaptive inverse KP), ``O.P. network`` (adaptive inverse GLO-MAP), else the kind itself."""
    kind = str(meta.get("controller") or "")
    k = kind.lower()
    if k.startswith("identify"):
        return "O.P. identification" if "glomap" in k else ("KP identification" if "kp" in k else kind)
    if k.startswith("pid") or k in ("pi", "pi_displacement"):
        return "PI"
    if "glomap" in k or "polynomial" in k or "op_network" in k:
        return "O.P. network"
    if "kp" in k:
        return "KP model"
    return kind or "?"


def test_kind(meta: Mapping[str, Any]) -> str:
    """``identification`` (an ``identify_*`` controller, or any run not tracking the
    displacement), ``sinusoid`` (sine reference: Table 4), ``step`` (step or staircase:
    Fig. 32), or ``other``."""
    if str(meta.get("controller") or "").startswith("identify") or \
            (meta.get("tracks") or "displacement") != "displacement":
        return "identification"
    ref = str(meta.get("reference") or "")
    if ref == "sine":
        return "sinusoid"
    if ref in ("step", "staircase"):
        return "step"
    return "other"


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
        add("loop_area", area, f"{run.units.get('temperature', 'C')}*{run.units.get('displacement', 'mm')}")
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
    note = (f"model_error column (the inverse model's identification error, measured minus modelled) "
            f"of each adaptive run: metrics.error_stats(t, model_error, 0, skip=the run's window). "
            f"model file fit_rms: the controller's own figure stored in the model file's provenance "
            f"(its window, for reference; not recomputed here). "
            f"The thesis shows the identification only as plots (Figs 28-30: the adaptive KP model "
            f"'can follow the SMA output perfectly'), with no number.")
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
