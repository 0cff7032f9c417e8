"""Fitting hysteresis models on recorded runs: the logic of ``smaexp fit``, free of the CLI.

A model maps one column of a dataset (``input``) to another (``output``); the thesis's inverse
models map displacement (mm) to temperature (degC), Ch. IV-E and VI-A (KP) and Ch. V-E..F
(GLO-MAP). Two methods:

- ``offline`` (default): KP by bounded, optionally ridge-regularized least squares on eq. (18)
  (:meth:`KPModel.fit`; bounds ``none`` | ``nonnegative`` (Ch. VI-A(d)) | ``eq29``);
  GLO-MAP by linear least squares on eq. (37)'s features (:meth:`GloMapModel.fit`).
- ``online``: the adaptive law run once over the recorded trajectory, from the initial
  weights, with the dataset's step as dt: KP eqs. (25), (26), (29) with ``gamma`` (default 10,
  Ch. VI-A(d)) and the projection bounds; GLO-MAP eqs. (38)-(40) with ``Gamma = gain I``
  (default 10, Ch. V-F). The stored model is the final weights (the thesis's "fixed model",
  Figs. 14 and 29); the a-priori errors during adaptation are reported as well.

Errors: RMS and max of ``y - y_hat`` and the relative error, RMS error / RMS of ``y - mean(y)``
(so 0 is perfect and 1 is no better than the output's mean), over the finite samples; the
prediction runs the model from its reset state over the whole trajectory (KP memory included).

Hyperparameters (``--set``; numbers may be given as text): KP ``K`` (int >= 2, default 10,
Ch. VI-A(a)), ``input_range`` (two numbers; default: covering the input's finite min and max,
Ch. VI-A(c), with the grid starting one ridge width below the min so that operator (0, 0) is
the output's offset, see :func:`_kp_range`), ``a`` (ridge width > 0; default eq. (43)), ``theta_init`` (``zeros`` | ``eq28``);
GLO-MAP ``n_elements`` (default 1), ``degree`` (default 3), ``input_range`` (default the input's
min/max), ``thesis_form`` (eq. (37) as printed, default false). Fit options: ``ridge``
(offline, >= 0), ``bounds`` (KP), ``gamma`` (KP online), ``gain`` (GLO-MAP online),
``dt`` (online; default the dataset's median step).
"""

from __future__ import annotations

import difflib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import pandas as pd
import yaml

from . import __version__
from .datafiles import SUFFIXES
from .errors import DataFileError, SmaexpError, UsageError

__all__ = ["Dataset", "ErrorStats", "FitResult", "MODELS", "load_dataset", "parse_settings",
           "error_stats", "fit_model", "default_model_path", "save_fit"]

MODELS = ("kp", "glomap")

_HYPER = {"kp": ("K", "input_range", "a", "theta_init"),
          "glomap": ("n_elements", "degree", "input_range", "thesis_form")}
_OPTIONS = {("kp", "offline"): ("bounds", "ridge"), ("kp", "online"): ("bounds", "gamma", "dt"),
            ("glomap", "offline"): ("ridge",), ("glomap", "online"): ("gain", "dt")}
_DEFAULTS = {"kp": {"K": 10, "a": None, "theta_init": "zeros", "bounds": "none", "ridge": 0.0,
                    "gamma": 10.0},
             "glomap": {"n_elements": 1, "degree": 3, "thesis_form": False, "ridge": 0.0,
                        "gain": 10.0}}
_BOUNDS = ("none", "nonnegative", "eq29")
_THETA_INIT = ("zeros", "eq28")


def _suggest(word: str, options: Iterable[str]) -> str:
    best = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.5)
    return f" (did you mean '{best[0]}'?)" if best else ""


# ---------------------------------------------------------------------------- datasets

@dataclass
class Dataset:
    """Columns of a stored run (``run_id`` set) or of a data file read on the fly (``file``)."""

    name: str
    frame: pd.DataFrame
    units: dict[str, str]
    run_id: str | None = None
    run_dir: Path | None = None
    file: Path | None = None
    sha256: str | None = None

    def column(self, name: str, option: str) -> np.ndarray:
        """Column ``name`` as float64; UsageError (naming ``option``) if there is none."""
        if name not in self.frame.columns:
            cols = [str(c) for c in self.frame.columns]
            raise UsageError(f"{self.name} has no column '{name}'{_suggest(name, cols)}; columns: "
                             + ", ".join(cols), key=option)
        return self.frame[name].to_numpy(dtype=np.float64, na_value=np.nan)

    def step(self) -> float:
        """Median time step (s) of the ``t`` column."""
        if "t" not in self.frame.columns:
            raise DataFileError("has no t column, so the online law has no dt (give --set dt=...)",
                                file=self.name)
        d = np.diff(self.frame["t"].to_numpy(dtype=np.float64))
        d = d[np.isfinite(d)]
        if d.size == 0 or not np.median(d) > 0:
            raise DataFileError("has no usable time step in its t column", file=self.name)
        return float(np.median(d))

    def provenance(self) -> dict:
        if self.run_id is not None:
            return {"run_id": self.run_id, "path": str(self.run_dir)}
        return {"file": str(self.file), "sha256": self.sha256}


def load_dataset(ref: str | os.PathLike, data_root: str | os.PathLike = "data", *,
                 column_map=None, units=None) -> Dataset:
    """A stored run (id, unique prefix/suffix, or run folder) or a data file (CSV/Parquet/.mat,
    read with :func:`smaexp.importer.read_recording` and ``column_map``/``units``; not
    stored)."""
    from .importer import read_recording
    from .run import store

    p = Path(ref)
    if p.is_file() or (p.suffix.lower() in SUFFIXES and not p.is_dir()):
        rec = read_recording(p, column_map, units)
        return Dataset(name=str(p), frame=rec.frame, units=rec.units, file=p.resolve(),
                       sha256=rec.info["source"]["sha256"])
    if column_map or units:
        raise UsageError("--map and --unit apply to data files only (a stored run is canonical)",
                         key="--map")
    run_dir = store.find_run(data_root, str(ref))
    table = store.read_signals_table(run_dir)
    return Dataset(name=run_dir.name, frame=table.to_pandas(), units=store.channel_units(table),
                   run_id=run_dir.name, run_dir=run_dir)


# ---------------------------------------------------------------------------- settings

def parse_settings(items: Sequence[str] | None) -> dict[str, Any]:
    """``["K=16", "input_range=[0, 1.8]", "bounds=eq29"]`` -> a dict of values (read as YAML;
    ``input_range=0,1.8`` also works). Names are checked by :func:`fit_model`."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(f"'{item}' is not name=value", key="--set")
        k, v = (s.strip() for s in item.split("=", 1))
        if not k:
            raise UsageError(f"'{item}' has no name", key="--set")
        if k in out:
            raise UsageError(f"'{k}' is set twice", key="--set")
        try:
            val = yaml.safe_load(v) if v else None
        except yaml.YAMLError:
            val = v
        if isinstance(val, str) and "," in val:
            val = [s.strip() for s in val.split(",")]
        out[k] = val
    return out


def _num(name: str, v, *, lo: float | None = None, strict: bool = False, allow_none=False):
    if v is None and allow_none:
        return None
    try:
        x = float(v)
        if isinstance(v, bool):
            raise ValueError
    except (TypeError, ValueError):
        raise UsageError(f"expected a number, got {v!r}", key=f"--set {name}") from None
    if not math.isfinite(x) or (lo is not None and (x <= lo if strict else x < lo)):
        rel = ">" if strict else ">="
        raise UsageError(f"expected a finite number{f' {rel} {lo:g}' if lo is not None else ''}, "
                         f"got {v!r}", key=f"--set {name}")
    return x


def _int(name: str, v, lo: int):
    try:
        if isinstance(v, bool):
            raise ValueError
        x = int(v) if isinstance(v, int) or (isinstance(v, str) and v.strip().lstrip("-").isdigit()) \
            else None
    except ValueError:
        x = None
    if x is None or x < lo:
        raise UsageError(f"expected an integer >= {lo}, got {v!r}", key=f"--set {name}")
    return x


def _bool(name: str, v):
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "false", "yes", "no", "1", "0"):
        return v.lower() in ("true", "yes", "1")
    if v in (0, 1):
        return bool(v)
    raise UsageError(f"expected true or false, got {v!r}", key=f"--set {name}")


def _choice(name: str, v, options: Sequence[str]):
    if v is None and "none" in options:
        return "none"
    if not isinstance(v, str) or v not in options:
        raise UsageError(f"expected one of {', '.join(options)}, got {v!r}{_suggest(str(v), options)}",
                         key=f"--set {name}")
    return v


def _range(name: str, v):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise UsageError(f"expected two numbers lo,hi (e.g. {name}=0,1.8), got {v!r}", key=f"--set {name}")
    lo, hi = (_num(name, x) for x in v)
    if not lo < hi:
        raise UsageError(f"expected lo < hi, got {v!r}", key=f"--set {name}")
    return (lo, hi)


def _coerce(name: str, v):
    if name in ("K",):
        return _int(name, v, 2)
    if name == "n_elements":
        return _int(name, v, 1)
    if name == "degree":
        return _int(name, v, 0)
    if name == "input_range":
        return _range(name, v)
    if name == "a":
        return _num(name, v, lo=0.0, strict=True, allow_none=True)
    if name in ("ridge", "gamma", "gain"):
        return _num(name, v, lo=0.0)
    if name == "dt":
        return _num(name, v, lo=0.0, strict=True)
    if name == "thesis_form":
        return _bool(name, v)
    if name == "bounds":
        return _choice(name, v, _BOUNDS)
    if name == "theta_init":
        return _choice(name, v, _THETA_INIT)
    raise AssertionError(name)


def _resolve_settings(kind: str, method: str, settings: dict[str, Any]) -> dict[str, Any]:
    allowed = _HYPER[kind] + _OPTIONS[(kind, method)]
    other = "online" if method == "offline" else "offline"
    for k in settings:
        if k in allowed:
            continue
        if k in _OPTIONS[(kind, other)]:
            raise UsageError(f"'{k}' applies to {other} fits" + (" (add --online)" if other == "online"
                                                                 else " (drop --online)"), key="--set")
        raise UsageError(f"unknown setting '{k}' for {kind}{_suggest(k, allowed)}; {method} "
                         f"{kind} settings: " + ", ".join(allowed), key="--set")
    out = {k: v for k, v in _DEFAULTS[kind].items() if k in allowed}
    out.update({k: _coerce(k, v) for k, v in settings.items()})
    return out


def _kp_range(u_min: float, u_max: float, K: int, a: float | None) -> tuple[float, float]:
    """Default KP grid for inputs in [u_min, u_max]: up to ``u_max``, and starting one ridge
    width ``a`` below ``u_min``, so that operator (0, 0) (``kappa = r(u - s_0)``, eq. (14)) is
    fully on for every sample and its weight is the output's constant offset (the KP sum has no
    other constant term; Table 3's large theta_11 plays that part). With ``a`` from eq. (43),
    ``a = (u_max - s_0) / (K - 1)`` and ``s_0 = u_min - a`` give
    ``s_0 = ((K - 1) u_min - u_max) / (K - 2)``. For K = 2 the data range itself is used."""
    if a is not None:
        return (u_min - float(a), u_max)
    if K <= 2:
        return (u_min, u_max)
    return (((K - 1) * u_min - u_max) / (K - 2), u_max)


# ---------------------------------------------------------------------------- errors

@dataclass
class ErrorStats:
    """Fit error on one dataset, in the output's unit (``relative`` is unitless)."""

    source: str
    rms: float
    max: float
    relative: float | None
    n: int
    n_ignored: int

    def as_dict(self) -> dict:
        return {"source": self.source, "rms": _finite(self.rms), "max": _finite(self.max),
                "relative": _finite(self.relative), "n": self.n, "n_ignored": self.n_ignored}


def _finite(x):
    return None if x is None or not math.isfinite(x) else float(x)


def error_stats(y, y_hat, source: str = "") -> ErrorStats:
    """RMS and max of ``y - y_hat``, and RMS error / RMS of ``y - mean(y)``, over the samples
    where both are finite (``relative`` is None when the output is constant)."""
    y = np.asarray(y, dtype=np.float64)
    y_hat = np.asarray(y_hat, dtype=np.float64)
    ok = np.isfinite(y) & np.isfinite(y_hat)
    n = int(np.count_nonzero(ok))
    if n == 0:
        return ErrorStats(source, math.nan, math.nan, None, 0, int(y.size))
    e = y[ok] - y_hat[ok]
    rms = float(np.sqrt(np.mean(e * e)))
    spread = float(np.sqrt(np.mean((y[ok] - np.mean(y[ok])) ** 2)))
    rel = rms / spread if spread > 0 else None
    return ErrorStats(source, rms, float(np.max(np.abs(e))), rel, n, int(y.size) - n)


# ---------------------------------------------------------------------------- fitting

@dataclass
class FitResult:
    """A fitted model with what it was fitted on and how well."""

    model: Any
    kind: str
    method: str
    input: str
    output: str
    input_unit: str
    output_unit: str
    settings: dict[str, Any]
    train: ErrorStats
    validation: list[ErrorStats] = field(default_factory=list)
    adaptive: ErrorStats | None = None
    dt: float | None = None
    sources: list[Dataset] = field(default_factory=list)
    validation_sources: list[Dataset] = field(default_factory=list)

    def hyperparameters(self) -> dict[str, Any]:
        return {k: self.settings[k] for k in _HYPER[self.kind] if k in self.settings}

    def provenance(self) -> dict:
        """What the model file records about this fit (see :mod:`smaexp.models.files`)."""
        return {
            "source_runs": [d.run_id for d in self.sources if d.run_id],
            "source_files": [d.provenance() for d in self.sources if not d.run_id],
            "validation_runs": [d.run_id for d in self.validation_sources if d.run_id],
            "validation_files": [d.provenance() for d in self.validation_sources if not d.run_id],
            "input_column": self.input, "input_unit": self.input_unit,
            "output_column": self.output, "output_unit": self.output_unit,
            "method": _METHOD_TEXT[(self.kind, self.method)],
            "options": {k: v for k, v in self.settings.items() if k not in _HYPER[self.kind]},
            "dt": self.dt,
            "fit_rms": _finite(self.train.rms),
            "fit_error": self.train.as_dict(),
            "adaptive_error": self.adaptive.as_dict() if self.adaptive else None,
            "validation_error": [v.as_dict() for v in self.validation],
            "smaexp_version": __version__,
        }


_METHOD_TEXT = {("kp", "offline"): "offline bounded least squares, eq. (18)",
                ("kp", "online"): "online normalized gradient with projection, eqs. (25)-(26), (29)",
                ("glomap", "offline"): "offline linear least squares, eq. (37)",
                ("glomap", "online"): "online gradient law, eqs. (38)-(40)"}


def _model_error(exc: SmaexpError, settings: dict, source: str) -> SmaexpError:
    """A model's own argument error (SpecError keyed by argument) as the user's error."""
    if exc.key and exc.key in settings:
        return UsageError(exc.message, key=f"--set {exc.key}")
    return DataFileError(exc.message, file=source)


def fit_model(train: Dataset | Sequence[Dataset], *, model: str, input: str, output: str,
              settings: dict[str, Any] | None = None, online: bool = False,
              validate: Dataset | Sequence[Dataset] | None = None) -> FitResult:
    """Fit a ``model`` (``kp`` | ``glomap``) from column ``input`` to column ``output`` of
    ``train`` (offline, or ``online``), then score it on ``train`` and each ``validate``
    dataset. ``settings``: hyperparameters and fit options (see the module docstring);
    unknown names and bad values are UsageErrors."""
    from .models.glomap import GloMapModel
    from .models.kp import KPModel, kp_bounds

    if model not in MODELS:
        raise UsageError(f"unknown model '{model}'{_suggest(model, MODELS)}; expected one of: "
                         + ", ".join(MODELS), key="--model")
    sources = [train] if isinstance(train, Dataset) else list(train)
    if len(sources) != 1:
        raise UsageError("fit one dataset at a time", key="RUN_OR_FILE")
    ds = sources[0]
    vals = [] if validate is None else ([validate] if isinstance(validate, Dataset) else list(validate))
    method = "online" if online else "offline"
    given = dict(settings or {})
    cfg = _resolve_settings(model, method, given)

    u = ds.column(input, "--input")
    y = ds.column(output, "--output")
    if "input_range" not in cfg:
        fin = u[np.isfinite(u)]
        if fin.size == 0 or not fin.min() < fin.max():
            raise DataFileError(f"input column '{input}' has no spread to set input_range from "
                                "(give --set input_range=lo,hi)", file=ds.name)
        lo, hi = float(fin.min()), float(fin.max())
        cfg["input_range"] = _kp_range(lo, hi, cfg["K"], cfg["a"]) if model == "kp" else (lo, hi)
    dt = None
    if online:
        dt = cfg.get("dt") or ds.step()
        cfg["dt"] = dt

    if np.count_nonzero(np.isfinite(u) & np.isfinite(y)) == 0:
        raise DataFileError(f"has no sample with both {input} and {output} finite", file=ds.name)
    errors = None
    try:
        if model == "kp":
            m = KPModel(K=cfg["K"], input_range=tuple(cfg["input_range"]), a=cfg["a"],
                        theta_init=cfg["theta_init"])
            bounds = None if cfg["bounds"] == "none" else cfg["bounds"]
            if online:
                lower, upper = kp_bounds(cfg["K"], bounds) if bounds else (None, None)
                m.init_weights()
                errors = m.adapt(u, y, dt, cfg["gamma"], lower, upper)
                m.reset()
            else:
                m.fit(u, y, bounds=bounds, ridge=cfg["ridge"])
        else:
            m = GloMapModel(n_elements=cfg["n_elements"], degree=cfg["degree"],
                            input_range=tuple(cfg["input_range"]), thesis_form=cfg["thesis_form"])
            if online:
                m.init_weights()
                errors = m.adapt(u, y, dt, cfg["gain"])
            else:
                m.fit(u, y, ridge=cfg["ridge"])
        train_stats = error_stats(y, m.predict(u), ds.name)
        adaptive = None
        if errors is not None:
            adaptive = error_stats(y, y - errors, ds.name + " (adaptive, a priori)")
        val_stats = []
        for v in vals:
            uv = v.column(input, "--input")
            yv = v.column(output, "--output")
            val_stats.append(error_stats(yv, m.predict(uv), v.name))
    except UsageError:
        raise
    except DataFileError:
        raise
    except SmaexpError as exc:
        raise _model_error(exc, cfg, ds.name) from None

    return FitResult(model=m, kind=model, method=method, input=input, output=output,
                     input_unit=ds.units.get(input, ""), output_unit=ds.units.get(output, ""),
                     settings=cfg, train=train_stats, validation=val_stats, adaptive=adaptive,
                     dt=dt, sources=sources, validation_sources=vals)


# ---------------------------------------------------------------------------- saving

def default_model_path(result: FitResult, cwd: str | os.PathLike | None = None) -> Path:
    """``<run>/models/<kind>-<input>-to-<output>-<method>.json`` for a stored run (a free name:
    ``-2``, ``-3``, ... appended if taken); for a data file, the same name with the file's stem
    in front, in ``cwd`` (default: the current folder)."""
    ds = result.sources[0]
    stem = f"{result.kind}-{_safe(result.input)}-to-{_safe(result.output)}-{result.method}"
    if ds.run_dir is not None:
        folder = Path(ds.run_dir) / "models"
    else:
        folder = Path(cwd) if cwd is not None else Path.cwd()
        stem = f"{_safe(Path(ds.name).stem)}-{stem}"
    path = folder / f"{stem}.json"
    n = 2
    while path.exists():
        path = folder / f"{stem}-{n}.json"
        n += 1
    return path


def _safe(name: str) -> str:
    return "".join(c if (c.isalnum() or c in "-_") else "-" for c in str(name)) or "x"


def save_fit(result: FitResult, path: str | os.PathLike | None = None) -> Path:
    """Write the model file (atomically, with :meth:`FitResult.provenance`); returns its path.
    The folder is created if needed (a run's ``models/``)."""
    from .models.files import save_model

    target = Path(path) if path is not None else default_model_path(result)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        return save_model(result.model, target, result.provenance())
    except OSError as exc:
        raise DataFileError(f"cannot write the model file ({exc.strerror or exc})", file=str(target)) from None
