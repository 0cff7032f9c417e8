"""What an adaptive controller leaves in its run folder, written by the session after the loop
(the controllers themselves do no I/O: they hand over ``weights_history()`` and ``models()``).

- ``weights.parquet``: the weights' trajectory, *wide* format: column ``t`` (s, run time of the
  copy, every ``outputs.weights_every_s``) and one float64 column per weight. KP: ``theta_i_j``
  for the upper triangle i <= j of the K x K matrix (row i = down switch s_i, column j = up
  switch s_j, Table 3's layout, 0-based). GLO-MAP: ``c0..c{n-1}`` (C of eq. (37), node-major)
  and, with a rate model, ``rate_c0..`` (eq. (42)). The schema metadata says which
  (``smaexp.kind``, ``smaexp.layout``).
- ``models/inverse_kp.json`` (or ``models/inverse_glomap.json`` and
  ``models/inverse_glomap_rate.json``): the final model as a model file
  (:func:`smaexp.models.files.save_model`) with provenance: the run id, input column
  ``displacement``, output column ``temperature`` (the rate model: their rates), method
  ``online`` (adapted in the run) or ``fixed`` (weights unchanged from ``model_file``), the
  identification RMS error ``fit_rms`` (deg C; a priori, over the last quarter of the run,
  ``fit_rms_window_s`` seconds, and,
  with an adaptation window, only where the displacement was inside it, where the model is
  meant to hold) and the whole run's RMS of every finite error, ``fit_rms_whole_run``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from smaexp.models.files import save_model
from smaexp.run.files import atomic_write

WEIGHTS_FILE = "weights.parquet"
MODELS_DIR = "models"


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def write_artifacts(ctrl, *, run_dir, run_id: str) -> dict[str, str]:
    """Write the weights' trajectory and the final model(s) of ``ctrl``; return
    ``{"weights": "weights.parquet", "<stem>": "models/<stem>.json", ...}``."""
    run_dir = Path(run_dir)
    t, W, names = ctrl.weights_history()
    cols = {"t": pa.array(t, type=pa.float64())}
    for k, name in enumerate(names):
        cols[name] = pa.array(W[:, k] if W.size else np.zeros(0), type=pa.float64())
    layout = ("upper triangle of theta[i, j], i <= j" if ctrl.kind == "kp"
              else "GLO-MAP coefficients, node-major (eq. 37)")
    table = pa.table(cols).replace_schema_metadata({
        "smaexp.kind": ctrl.kind, "smaexp.layout": layout, "smaexp.run_id": run_id,
        "smaexp.weights_every_s": repr(float(ctrl.weights_every_s))})
    atomic_write(run_dir / WEIGHTS_FILE, lambda tmp: pq.write_table(table, tmp))
    out = {"weights": WEIGHTS_FILE}

    duration = float(getattr(ctrl, "_t_last", 0.0))
    last = max(duration / 4.0, 0.0) or None
    src = dict(ctrl.model_source or {})
    method = "online" if ctrl.adapt else "fixed"
    (run_dir / MODELS_DIR).mkdir(exist_ok=True)
    for stem, model in ctrl.models().items():
        rate = stem.endswith("_rate")
        prov = {
            "source_runs": [run_id] + list(src.get("source_runs", [])),
            "input_column": "displacement_rate" if rate else "displacement",
            "output_column": "temperature_rate" if rate else "temperature",
            "input_unit": "mm/s" if rate else "mm",
            "output_unit": "degC/s" if rate else "degC",
            "method": method,
            "controller_mode": ctrl.mode,
        }
        if not rate:
            windowed = ctrl.adapt_range is not None
            prov["fit_rms"] = _finite_or_none(ctrl.identification_rms(last, in_window=windowed))
            prov["fit_rms_window_s"] = last
            if windowed:
                prov["fit_rms_displacement_mm"] = [float(v) for v in ctrl.adapt_range]
            prov["fit_rms_whole_run"] = _finite_or_none(ctrl.identification_rms())
        if ctrl.kind == "kp":
            prov["gamma"] = float(ctrl.gamma)
            prov["bounds"] = ctrl.bounds if isinstance(ctrl.bounds, str) else "custom"
        else:
            prov["gain"] = float(ctrl.rate_gain if rate else ctrl.gain)
        if src.get("model_file"):
            prov["initial_model_file"] = str(src["model_file"])
        rel = f"{MODELS_DIR}/{stem}.json"
        save_model(model, run_dir / rel, provenance=prov)
        out[stem] = rel
    return out
