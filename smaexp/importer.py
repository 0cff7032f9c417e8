"""Recorded hardware runs into the store: CSV, Parquet or MATLAB .mat -> a run folder.

An imported run looks like a simulated one (``<data>/runs/<run_id>/signals.parquet`` with
unit/role/description field metadata, ``meta.json``) so that every tool that reads runs (replay,
``smaexp fit``, reports) reads it the same way. Its meta has ``kind: imported``, status
``completed``, the source file's path and sha256, the column map, the unit conversions, the
import time and the smaexp version.

Canonical columns (units as stored):

==============  =====  ==========================================  =============================
column          unit   source units accepted (``--unit col=U``)     required
==============  =====  ==========================================  =============================
t               s      s, ms, us                                    yes
displacement    mm     m, cm, mm, um, in                            yes
temperature     degC   C (also degC), K, F (also degF)              yes
voltage         V      V, mV                                        yes
reference       mm     as displacement; or C/K/F (stored in degC)   no
current         A      A, mA                                        no
==============  =====  ==========================================  =============================

A column is found under its canonical name unless ``--map canonical=source`` names another
(``--map t=time,displacement=pos``); other columns of the file are ignored (listed in meta).

Rules:

- Time must be finite and strictly increasing: the first offending row is named (its CSV line,
  counting the header as line 1, or its 0-based row for Parquet/.mat). Time is shifted to start
  at 0 (the runner's ``t = k dt`` convention); the offset is kept in meta (``t_offset_s``).
- NaN cells in the other columns (empty CSV cells, NaN in Parquet/.mat) are kept as NaN and
  counted (``nan_rows``, and per column).
- Everything is checked before the run folder exists; the dataset and meta are written with the
  store's atomic helpers, and a failure while writing removes the folder. A failing import
  therefore leaves no run folder.

Every problem with the file is a :class:`~smaexp.errors.DataFileError` naming the file (and the
line or column); every bad ``--map``/``--unit`` value a :class:`~smaexp.errors.UsageError`.
"""

from __future__ import annotations

import difflib
import hashlib
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from . import __version__
from .datafiles import SUFFIXES, read_table
from .errors import DataFileError, UsageError
from .protocols import Channel
from .run import provenance, store
from .run.files import atomic_write

__all__ = ["CANONICAL", "REQUIRED", "UNITS", "Recording", "parse_pairs", "convert",
           "read_recording", "import_recording", "file_sha256"]

#: canonical column -> (stored unit, role, description)
CANONICAL: dict[str, tuple[str, str, str]] = {
    "t": ("s", "time", "time since the start of the recording"),
    "displacement": ("mm", "measurement", "recorded displacement of the load (LVDT)"),
    "temperature": ("degC", "measurement", "recorded wire temperature (thermocouple)"),
    "voltage": ("V", "command", "recorded voltage applied to the wire"),
    "reference": ("mm", "reference", "recorded reference signal"),
    "current": ("A", "measurement", "recorded wire current"),
}
REQUIRED = ("t", "displacement", "temperature", "voltage")

_Conv = tuple[str, float, float]  # (stored unit, scale, offset): stored = scale * x + offset

_LENGTH = {"m": 1000.0, "cm": 10.0, "mm": 1.0, "um": 1e-3, "in": 25.4}
_TEMP = {"C": (1.0, 0.0), "degC": (1.0, 0.0), "K": (1.0, -273.15), "F": (5.0 / 9.0, -32.0 * 5.0 / 9.0),
         "degF": (5.0 / 9.0, -32.0 * 5.0 / 9.0)}

#: canonical column -> source unit -> (stored unit, scale, offset)
UNITS: dict[str, dict[str, _Conv]] = {
    "t": {"s": ("s", 1.0, 0.0), "ms": ("s", 1e-3, 0.0), "us": ("s", 1e-6, 0.0)},
    "displacement": {u: ("mm", s, 0.0) for u, s in _LENGTH.items()},
    "temperature": {u: ("degC", s, o) for u, (s, o) in _TEMP.items()},
    "voltage": {"V": ("V", 1.0, 0.0), "mV": ("V", 1e-3, 0.0)},
    "reference": {**{u: ("mm", s, 0.0) for u, s in _LENGTH.items()},
                  **{u: ("degC", s, o) for u, (s, o) in _TEMP.items()}},
    "current": {"A": ("A", 1.0, 0.0), "mA": ("A", 1e-3, 0.0)},
}
_DEFAULT_UNIT = {"t": "s", "displacement": "mm", "temperature": "C", "voltage": "V",
                 "reference": "mm", "current": "A"}


@dataclass
class Recording:
    """A recorded run read into canonical columns, not (yet) stored.

    ``frame`` holds float64 columns in the order of :data:`CANONICAL` (those present), in
    stored units, time from 0; ``channels`` their units/roles; ``info`` what meta.json records
    about the source (path, sha256, format, column map, units, NaN counts, time step).
    """

    frame: pd.DataFrame
    channels: list[Channel]
    info: dict = field(default_factory=dict)

    @property
    def units(self) -> dict[str, str]:
        return {c.name: c.unit for c in self.channels}


def suggest(word: str, options) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``options``, or an empty string."""
    best = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.6)
    return f" (did you mean '{best[0]}'?)" if best else ""


def parse_pairs(items: str | list[str] | tuple[str, ...] | Mapping[str, str] | None,
                option: str) -> dict[str, str]:
    """``"a=x,b=y"`` (or a list of such strings, or a mapping) -> ``{"a": "x", "b": "y"}``.

    ``option`` names the command-line option in errors (``--map``, ``--unit``).
    """
    if items is None:
        return {}
    if isinstance(items, Mapping):
        return {str(k).strip(): str(v).strip() for k, v in items.items()}
    if isinstance(items, str):
        items = [items]
    out: dict[str, str] = {}
    for item in items:
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                continue
            if "=" not in part:
                raise UsageError(f"'{part}' is not name=value", key=option)
            k, v = (s.strip() for s in part.split("=", 1))
            if not k or not v:
                raise UsageError(f"'{part}' is not name=value", key=option)
            if k in out and out[k] != v:
                raise UsageError(f"'{k}' is given twice ({out[k]!r} and {v!r})", key=option)
            out[k] = v
    return out


def _check_names(names, option: str) -> None:
    for k in names:
        if k not in CANONICAL:
            raise UsageError(f"unknown column '{k}'{suggest(k, CANONICAL)}; canonical columns: "
                             + ", ".join(CANONICAL), key=option)


def convert(column: str, unit: str) -> _Conv:
    """The conversion of ``column`` given in source ``unit``: ``(stored unit, scale, offset)``,
    stored value = scale * source value + offset. UsageError for an unknown unit."""
    table = UNITS[column]
    if unit not in table:
        raise UsageError(f"unknown unit '{unit}' for {column}{suggest(unit, table)}; expected one of: "
                         + ", ".join(table), key=f"--unit {column}")
    return table[unit]


def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return "sha256:" + h.hexdigest()


def _row_name(fmt: str, row: int) -> dict:
    """Where row ``row`` (0-based data row) is, for an error: the CSV line (header = line 1)."""
    return {"line": row + 2} if fmt == "csv" else {}


def _at_row(fmt: str, row: int) -> str:
    """`` at row N (0-based)`` for formats without lines; CSV errors carry the line instead."""
    return "" if fmt == "csv" else f" at row {row} (0-based)"


def read_recording(path: str | os.PathLike, column_map=None, units=None) -> Recording:
    """Read ``path`` (CSV/Parquet/.mat) into canonical columns in stored units; nothing is
    written. ``column_map`` (canonical -> source column) and ``units`` (canonical -> source
    unit) take a mapping, ``"a=x,b=y"`` strings or a list of them."""
    p = Path(path)
    cmap = parse_pairs(column_map, "--map")
    umap = parse_pairs(units, "--unit")
    _check_names(cmap, "--map")
    _check_names(umap, "--unit")
    convs = {c: convert(c, umap.get(c, _DEFAULT_UNIT[c])) for c in CANONICAL}

    if p.is_file() and p.stat().st_size == 0:
        raise DataFileError("file is empty (expected a header and rows of numbers)", file=str(p))
    df = read_table(p)
    fmt = SUFFIXES[p.suffix.lower()]
    cols = [str(c) for c in df.columns]
    source: dict[str, str] = {}
    for canon in CANONICAL:
        src = cmap.get(canon, canon)
        if src in cols:
            source[canon] = src
        elif canon in cmap:
            raise DataFileError(f"has no column '{src}' (mapped to {canon} by --map){suggest(src, cols)}; "
                                "columns: " + ", ".join(cols), file=str(p))
    missing = [c for c in REQUIRED if c not in source]
    if missing:
        raise DataFileError(f"has no column for {', '.join(missing)}; columns: {', '.join(cols)} "
                            "(name them with --map, e.g. --map " + ",".join(f"{m}=<column>" for m in missing)
                            + ")", file=str(p))
    unused_units = [c for c in umap if c not in source]
    if unused_units:
        raise UsageError(f"--unit given for {', '.join(unused_units)}, which the file does not have",
                         key="--unit")

    data: dict[str, np.ndarray] = {}
    for canon, src in source.items():
        col = df[src]
        try:
            raw = pd.to_numeric(col, errors="raise").to_numpy(dtype=np.float64, na_value=np.nan)
        except (TypeError, ValueError):
            bad = pd.to_numeric(col, errors="coerce").isna() & col.notna()
            row = int(np.flatnonzero(bad.to_numpy())[0]) if bad.any() else 0
            raise DataFileError(f"column '{src}' has a non-numeric value {col.iloc[row]!r}{_at_row(fmt, row)}",
                                file=str(p), **_row_name(fmt, row)) from None
        unit, scale, offset = convs[canon]
        data[canon] = raw * scale + offset if (scale != 1.0 or offset != 0.0) else raw.copy()

    t = data["t"]
    n = t.size
    bad_t = ~np.isfinite(t)
    if bad_t.any():
        row = int(np.flatnonzero(bad_t)[0])
        raise DataFileError(f"time column '{source['t']}' is not a number{_at_row(fmt, row)}",
                            file=str(p), **_row_name(fmt, row))
    if n >= 2:
        step = np.diff(t)
        bad = np.flatnonzero(~(step > 0))
        if bad.size:
            row = int(bad[0]) + 1
            raise DataFileError(f"time column '{source['t']}' is not strictly increasing{_at_row(fmt, row)} "
                                f"({float(t[row - 1])!r} s, then {float(t[row])!r} s)", file=str(p),
                                **_row_name(fmt, row))
    t0 = float(t[0])
    data["t"] = t - t0

    nan_per_col = {c: int(np.count_nonzero(np.isnan(v))) for c, v in data.items() if c != "t"}
    nan_rows = int(np.count_nonzero(np.any(np.isnan(np.column_stack([data[c] for c in data if c != "t"])),
                                           axis=1))) if n else 0
    channels = []
    stored_units = {}
    for canon in data:
        unit = convs[canon][0]
        stored_units[canon] = unit
        _, role, desc = CANONICAL[canon]
        channels.append(Channel(canon, unit, role, desc))
    frame = pd.DataFrame(data, columns=list(data))

    step = np.diff(data["t"])
    dt = float(np.median(step)) if step.size else None
    info = {
        "source": {"path": str(p.resolve()), "format": fmt, "sha256": file_sha256(p),
                   "columns": cols, "n_rows": n},
        "column_map": source,
        "ignored_columns": [c for c in cols if c not in source.values()],
        "units": {c: {"source": umap.get(c, _DEFAULT_UNIT[c]), "stored": convs[c][0],
                      "scale": convs[c][1], "offset": convs[c][2]} for c in source},
        "t_offset_s": t0,
        "dt_s": dt,
        "dt_range_s": [float(step.min()), float(step.max())] if step.size else None,
        "duration_s": float(data["t"][-1]) if n else 0.0,
        "n_samples": n,
        "nan_rows": nan_rows,
        "nan_per_column": nan_per_col,
    }
    return Recording(frame=frame, channels=channels, info=info)


def _table(rec: Recording, run_id: str) -> pa.Table:
    schema = store.arrow_schema(rec.channels, {"smaexp.run_id": run_id, "smaexp.kind": "imported"})
    arrays = [pa.array(rec.frame[c.name].to_numpy(dtype=np.float64)) for c in rec.channels]
    return pa.Table.from_arrays(arrays, schema=schema)


def import_recording(path: str | os.PathLike, data_root: str | os.PathLike, *, column_map=None,
                     units=None, name: str | None = None,
                     clock: Callable[[], str] = store.now_iso) -> tuple[str, Path, dict]:
    """Import ``path`` as a dataset under ``<data_root>/runs``; returns ``(run_id, run_dir,
    meta)``. The file is read and checked completely before the folder is made; a failure
    while writing removes the folder."""
    rec = read_recording(path, column_map, units)
    p = Path(path)
    name = name or p.stem
    store.prepare_data_root(data_root)
    run_id, run_dir = store.new_run_dir(data_root, name)
    try:
        table = _table(rec, run_id)
        atomic_write(run_dir / store.SIGNALS, lambda tmp: pq.write_table(table, tmp, row_group_size=65536))
        now = clock()
        info = rec.info
        meta = {
            "run_id": run_id,
            "name": name,
            "description": f"imported from {p.name}",
            "kind": "imported",
            "status": "completed",
            "reason": None,
            "start_time": now,
            "end_time": now,
            "import_time": now,
            "source": info["source"],
            "column_map": info["column_map"],
            "ignored_columns": info["ignored_columns"],
            "unit_conversions": info["units"],
            "t_offset_s": info["t_offset_s"],
            "dt_s": info["dt_s"],
            "dt_range_s": info["dt_range_s"],
            "duration_s": info["duration_s"],
            "n_samples": info["n_samples"],
            "nan_rows": info["nan_rows"],
            "nan_per_column": info["nan_per_column"],
            "plant": "recorded",
            "controller": None,
            "reference": "recorded" if "reference" in rec.frame else None,
            "smaexp_version": __version__,
            "environment": provenance.environment(),
            "columns": {c.name: {"unit": c.unit, "role": c.role, "description": c.description}
                        for c in rec.channels},
            "metrics": {},
        }
        meta = _finite_json(meta)
        store.write_meta(run_dir, meta)
    except BaseException:
        shutil.rmtree(run_dir, ignore_errors=True)
        raise
    return run_id, run_dir, meta


def _finite_json(obj):
    """meta.json must be strict JSON: non-finite floats become None."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite_json(v) for v in obj]
    return obj
