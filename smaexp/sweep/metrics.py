"""A run's row in the sweep table: status, timing and metrics, read from its run folder.

The metrics are the run's own (``meta.json`` ``metrics``, as ``smaexp run`` stored them), or,
with ``skip_s``, the error metrics recomputed over ``t >= t[0] + skip_s`` from the dataset:
the tuning log (experiments/thesis/README.md) scores runs by the RMS error after the first
10 s. That pass reads three columns one record batch at a time (memory flat in run length)
and gives the numbers :func:`smaexp.metrics.core.error_stats` gives on whole arrays
(tests/test_sweep_metrics.py checks it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

#: error metrics first in the table, in this order; other numeric metrics follow
ERROR_METRICS = ("rms_error", "max_error", "mean_error")


def error_stats_after(run_dir: Path, tracks: str, skip_s: float, batch_rows: int = 65536) -> dict[str, Any]:
    """``rms_error``, ``max_error``, ``mean_error``, ``n_samples``, ``n_ignored``, ``duration``
    of ``reference - tracks`` over the samples with ``t >= t[0] + skip_s`` (NaN samples ignored
    and counted, as in :func:`smaexp.metrics.core.error_stats`); {} when the dataset lacks
    the columns."""
    from ..store.dataset import has_dataset, iter_signals, signals_schema

    n = ignored = 0
    sum_e = sum_e2 = 0.0
    max_e = -math.inf
    t_first = t_start = t_used0 = t_used1 = None
    if not has_dataset(run_dir) or not {"t", "reference", tracks} <= set(signals_schema(run_dir).names):
        return {}
    # one row group (or a part's record batch) at a time
    for batch in iter_signals(run_dir, ["t", "reference", tracks], batch_rows=batch_rows):
        t = batch["t"]
        if not len(t):
            continue
        if t_first is None:
            t_first = float(t[0])
            t_start = t_first + skip_s
        r = batch["reference"]
        y = batch[tracks]
        inside = t >= t_start
        ok = inside & np.isfinite(r) & np.isfinite(y)
        e = r[ok] - y[ok]
        ignored += int(np.count_nonzero(inside)) - e.size
        if e.size:
            n += e.size
            sum_e += float(np.sum(e))
            sum_e2 += float(np.sum(e * e))
            max_e = max(max_e, float(np.max(np.abs(e))))
            tt = t[ok]
            t_used0 = float(tt[0]) if t_used0 is None else t_used0
            t_used1 = float(tt[-1])
    if t_first is None:
        return {}
    if n == 0:
        return {"rms_error": None, "max_error": None, "mean_error": None, "n_samples": 0,
                "n_ignored": ignored, "duration": 0.0}
    return {"rms_error": math.sqrt(sum_e2 / n), "max_error": max_e, "mean_error": sum_e / n,
            "n_samples": n, "n_ignored": ignored, "duration": t_used1 - t_used0}


def run_row(run_dir: Path, meta: Mapping[str, Any], skip_s: float | None) -> dict[str, Any]:
    """The table's columns for one run (besides the point's overrides and seed)."""
    met = dict(meta.get("metrics") or {})
    row: dict[str, Any] = {
        "run_id": meta.get("run_id"),
        "status": meta.get("status"),
        "reason": meta.get("reason"),
        "unit": met.pop("unit", None),
        "wall_s": (meta.get("loop") or {}).get("wall_s"),
    }
    tracks = met.pop("tracks", None) or meta.get("tracks")
    if skip_s is not None:
        from ..metrics.windows import open_loop

        met = error_stats_after(run_dir, tracks, skip_s) if tracks and not open_loop(tracks) else {}
        row["skip_s"] = float(skip_s)
    if meta.get("metrics_note") and not met:
        row["metrics_note"] = meta["metrics_note"]  # why the point has no metrics (open loop)
    for k, v in met.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) and v is not None:
            v = json.dumps(v)  # e.g. a metrics window: kept, as text
        row[k] = v
    return row


def window_cell(row: Mapping[str, Any]) -> str:
    """The samples a point's error metrics cover, in seconds: ``t = 10-25 s`` (the run's own
    window, ``metrics.window``), ``t >= t0 + 5 s`` (``--skip``), or "" when there are none."""
    skip = row.get("skip_s")
    if skip is not None and not (isinstance(skip, float) and math.isnan(skip)):
        return f"t >= t0 + {float(skip):g} s"
    w = row.get("window")
    if isinstance(w, str):
        try:
            w = json.loads(w)
        except ValueError:
            return ""
    if not isinstance(w, Mapping) or w.get("from_s") is None or w.get("to_s") is None:
        return ""
    return f"t = {float(w['from_s']):.4g}-{float(w['to_s']):.4g} s"


def score_text(row: Mapping[str, Any]) -> str:
    """A point's score as a progress line gives it: ``rms_error 0.01061 mm over t = 10-25 s``;
    for a point without one, why (``metrics_note``), else ""."""
    rms = row.get("rms_error")
    if not isinstance(rms, (int, float)) or isinstance(rms, bool) or math.isnan(rms):
        note = row.get("metrics_note")
        return str(note).split(" (")[0] if isinstance(note, str) else ""
    unit = row.get("unit") if isinstance(row.get("unit"), str) and row.get("unit") != "1" else ""
    where = window_cell(row)
    return f"rms_error {rms:.4g}{f' {unit}' if unit else ''}" + (f" over {where}" if where else "")
