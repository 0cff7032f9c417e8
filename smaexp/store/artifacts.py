"""What an adaptive controller leaves in its run folder, written by the session (the controllers
themselves do no I/O: they hand over their weight records and ``models()``).

- ``weights.parquet``: the weights' trajectory, *wide* format: column ``t`` (s, run time of the
  copy, every ``outputs.weights_every_s``) and one float64 column per weight. KP: ``theta_i_j``
  for the upper triangle i <= j of the K x K matrix (row i = down switch s_i, column j = up
  switch s_j, Table 3's layout, 0-based). GLO-MAP: ``c0..c{n-1}`` (C of eq. (37), node-major)
  and, with a rate model, ``rate_c0..`` (eq. (42)). The schema metadata says which
  (``smaexp.kind``, ``smaexp.layout``). Written as the run goes (:class:`WeightsWriter`): the
  controller's records (``drain_weights()``, taken after every block) become a part file
  ``weights.parts/part-NNNNN.arrow`` each time the dataset is flushed (the record of a run
  that dies), and the same rows are streamed into ``weights.parquet`` itself, as the dataset
  is (a hidden temporary file the close completes and renames, so the close merges nothing;
  the parts are merged only where the stream cannot: it failed, or ``smaexp runs --repair``);
  a controller without ``drain_weights`` hands over its whole ``weights_history()`` at close
  instead.
- ``models/inverse_kp.json`` (or ``models/inverse_glomap.json`` and
  ``models/inverse_glomap_rate.json``): the final model as a model file
  (:func:`smaexp.models.files.save_model`) with provenance: the run id, input column
  ``displacement``, output column ``temperature`` (the rate model: their rates), method
  ``online`` (adapted in the run) or ``fixed`` (weights unchanged from ``model_file``), the
  identification RMS error ``fit_rms`` (deg C; a priori, over the last quarter of the run,
  ``fit_rms_window_s`` seconds, and,
  with an adaptation window, only where the displacement was inside it, where the model is
  meant to hold) and the whole run's RMS of every finite error, ``fit_rms_whole_run``; both
  from the dataset's ``model_error`` (and ``displacement``) columns, read a row group at a
  time (:func:`identification_fit`).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from smaexp.metrics.sums import ChunkedSum
from smaexp.models.files import save_model
from smaexp.store import dataset
from smaexp.store.streamed import GuardedStream, StreamedDataset
from smaexp.fileio import atomic_write

WEIGHTS_FILE = "weights.parquet"
WEIGHTS_PARTS = "weights.parts"
MODELS_DIR = "models"


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def has_artifacts(ctrl) -> bool:
    """Whether ``ctrl`` leaves weights and models (an adaptive inverse controller)."""
    return hasattr(ctrl, "models") and (hasattr(ctrl, "drain_weights") or hasattr(ctrl, "weights_history"))


class WeightsWriter:
    """``weights.parquet`` of ``ctrl``, written as the run goes (module docstring).

    ``collect()`` takes the controller's records since the last call (``drain_weights()``;
    the session calls it after every block, in the loop's thread, the controller's own);
    ``flush()`` writes what was collected as one part file and into the streamed file (at
    every flush of the dataset, possibly in the dataset's writer thread; with ``durable`` each
    part is fsynced, as the dataset's are); ``close()`` collects and writes the rest and
    completes the streamed file (or merges the parts). Memory: the records of one flush
    interval and one row group.
    """

    def __init__(self, ctrl, run_dir, run_id: str, *, durable: bool = True):
        self.ctrl = ctrl
        self.run_dir = Path(run_dir)
        self.durable = durable
        layout = ("upper triangle of theta[i, j], i <= j" if ctrl.kind == "kp"
                  else "GLO-MAP coefficients, node-major (eq. 37)")
        self.metadata = {"smaexp.kind": ctrl.kind, "smaexp.layout": layout, "smaexp.run_id": run_id,
                         "smaexp.weights_every_s": repr(float(ctrl.weights_every_s))}
        self.streams = hasattr(ctrl, "drain_weights")
        self._pending: list[tuple] = []
        self._n_parts = 0
        self._rows = 0       # rows in the parts
        self._stream = GuardedStream(lambda first: StreamedDataset(
            self.run_dir, first.schema, sync=True, name=WEIGHTS_FILE,
            row_group_rows=dataset.rows_per_group(first.num_columns),  # flat in run length
            write_options=dataset.WRITE_OPTIONS))

    def _table(self, t, W, names) -> pa.Table:
        cols = [dataset.f64_array(np.asarray(t, dtype=np.float64))]
        W = np.asarray(W, dtype=np.float64).reshape(len(cols[0]), len(names))
        cols += [dataset.f64_array(W[:, k]) for k in range(len(names))]  # (copies: columns of W)
        return pa.Table.from_arrays(cols, names=["t", *names]).replace_schema_metadata(self.metadata)

    def collect(self) -> None:
        if self.streams:
            rec = self.ctrl.drain_weights()  # (t, W), or (t, W, names)
            if len(rec[0]):
                names = list(rec[2]) if len(rec) > 2 else self.ctrl.weight_names()
                self._pending.append((np.asarray(rec[0], dtype=np.float64),
                                      np.asarray(rec[1], dtype=np.float64), names))

    def flush(self) -> None:
        pending, self._pending = self._pending, []  # one swap: collect() may run meanwhile
        if not pending:
            return
        table = self._table(np.concatenate([p[0] for p in pending]),
                            np.concatenate([p[1] for p in pending]), pending[0][2])
        parts = self.run_dir / WEIGHTS_PARTS
        parts.mkdir(exist_ok=True)
        dataset.write_part(parts / dataset.part_name(self._n_parts), table, sync=self.durable)
        self._n_parts += 1
        self._rows += table.num_rows
        self._stream.add(table)

    def discard_stream(self) -> None:
        """Drop the streamed file (the run ends without a close: its parts are the record)."""
        self._stream.discard()

    def close(self) -> str:
        """Write ``weights.parquet`` (the streamed file completed, or the parts merged, or from
        ``weights_history()``); returns its name in the run folder."""
        target = self.run_dir / WEIGHTS_FILE
        if self.streams:
            self.collect()
            self.flush()
            stream = self._stream.take()
            if stream is not None and stream.received == self._rows:
                try:
                    stream.finish(target, {})
                except BaseException:
                    stream.discard()  # the parts hold every row
                    raise
                shutil.rmtree(self.run_dir / WEIGHTS_PARTS, ignore_errors=True)
                return WEIGHTS_FILE
            if stream is not None:
                stream.discard()
            rows = dataset.rows_per_group(1 + len(self.ctrl.weight_names()))  # flat in run length
            if dataset.compact(self.run_dir, parts_dir=WEIGHTS_PARTS, target=WEIGHTS_FILE,
                               row_group_rows=rows) is not None:
                return WEIGHTS_FILE
            names = self.ctrl.weight_names()
            table = self._table(np.zeros(0), np.zeros((0, len(names))), names)
        else:
            table = self._table(*self.ctrl.weights_history())
        atomic_write(target, lambda tmp: pq.write_table(table, tmp, **dataset.WRITE_OPTIONS))
        return WEIGHTS_FILE


def identification_fit(run_dir, adapt_range=None, columns=None) -> dict[str, float]:
    """The identification RMS errors of a run of an inverse controller, from its dataset's
    ``model_error`` (deg C) and ``displacement`` (mm) columns, a row group at a time; or from
    ``columns`` (``t``, ``model_error``, ``displacement``: every row the dataset holds, as the
    data sink kept them), the same floats without reading the file (:class:`ChunkedSum` does
    not depend on how its values arrive).

    ``fit_rms``: over the last quarter of the run (``fit_rms_window_s`` = a quarter of the
    last row's time, counted in rows as ``round(window / step)``), and with ``adapt_range``
    only the rows whose displacement is inside it; ``fit_rms_whole_run``: every finite error.
    Non-finite errors (skipped updates) are left out; NaN where no error is left.
    """
    run_dir = Path(run_dir)
    if columns is not None and not all(k in columns for k in ("t", "model_error", "displacement")):
        columns = None
    if columns is not None:
        n = len(columns["t"])
        t_last = float(columns["t"][-1]) if n else 0.0
        chunks = [{"model_error": np.asarray(columns["model_error"], dtype=np.float64),
                   "displacement": np.asarray(columns["displacement"], dtype=np.float64)}] if n else []
    else:
        n = dataset.signals_rows(run_dir)
        t_last = dataset.last_value(run_dir, "t") if n else 0.0
        chunks = dataset.iter_signals(run_dir, ["model_error", "displacement"]) if n else []
    window = max(t_last / 4.0, 0.0) or None
    start = 0
    if window is not None and n and t_last > 0:
        step = t_last / max(n - 1, 1)
        start = max(n - max(int(round(window / step)), 1), 0)
    lo, hi = (float(adapt_range[0]), float(adapt_range[1])) if adapt_range is not None else (-math.inf, math.inf)
    whole, tail = ChunkedSum(), ChunkedSum()
    row = 0
    if n:
        for c in chunks:
            e, d = c["model_error"], c["displacement"]
            fin = np.isfinite(e)
            whole.add((e * e)[fin])
            if row + e.size > start:
                i = max(start - row, 0)
                keep = fin[i:] & (lo <= d[i:]) & (d[i:] <= hi) if adapt_range is not None else fin[i:]
                tail.add((e[i:] * e[i:])[keep])
            row += e.size
    rms = lambda acc: float(np.sqrt(acc.mean())) if acc.n else math.nan  # noqa: E731
    return {"fit_rms": rms(tail), "fit_rms_window_s": window, "fit_rms_whole_run": rms(whole)}


def write_artifacts(ctrl, *, run_dir, run_id: str, weights: WeightsWriter | None = None,
                    columns=None) -> dict[str, str]:
    """Write the weights' trajectory (closing ``weights``, or all at once) and the final
    model(s) of ``ctrl``, with the identification errors of the run's dataset (which must be
    written: the session calls this after the dataset's close; ``columns``: its columns as the
    data sink kept them, if it did, see :func:`identification_fit`); return
    ``{"weights": "weights.parquet", "<stem>": "models/<stem>.json", ...}``."""
    run_dir = Path(run_dir)
    out = {"weights": (weights or WeightsWriter(ctrl, run_dir, run_id)).close()}
    fit = identification_fit(run_dir, ctrl.adapt_range, columns)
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
            prov["fit_rms"] = _finite_or_none(fit["fit_rms"])
            prov["fit_rms_window_s"] = fit["fit_rms_window_s"]
            if ctrl.adapt_range is not None:
                prov["fit_rms_displacement_mm"] = [float(v) for v in ctrl.adapt_range]
            prov["fit_rms_whole_run"] = _finite_or_none(fit["fit_rms_whole_run"])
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
