"""Stored runs as the plant fit and the twin comparison need them: drive and position in time.

An open-loop recording (:func:`load_open_loop`) is a run with ``t`` (s), a drive and
``displacement`` (mm, positive up: the wire contracts). The drive is the ``duty`` channel
(a PWM duty 0..1 of a supply voltage, from the run's metadata ``supply_v``, the Parquet schema
``smaexp.supply_v``, or ``--supply-v``) when the run has one, else ``voltage`` (V). (A PWM
rig, live or simulated, records the duty in the row of the command that asked for it.) A
closed-loop recording (:func:`load_closed_loop`) has ``t``, ``reference`` and
``displacement``; its drive is kept when recorded. Imported and simulated runs read alike
(``smaexp import`` and ``smaexp run`` store the same layout).

Timing (the runner's zero-order hold): the drive of row k acts from t_k to t_(k+1), and
row k's displacement is measured at t_k, so a simulation of n rows has n - 1 steps of
dt_k = t_(k+1) - t_k. Non-finite drive samples count as no drive; non-finite positions are
left out of every error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DataFileError
from ..store import catalog as store
from ..store.names import find_run


@dataclass
class Recording:
    """One stored run's signals (float64 arrays of equal length) and where it came from."""

    name: str
    run_id: str
    run_dir: Path
    t: np.ndarray
    position: np.ndarray
    drive: np.ndarray | None            # duty (0..1) or voltage (V); None if not recorded
    drive_kind: str | None              # "duty" | "voltage" | None
    supply_v: float | None = None       # PWM supply (V): the wire is PWM-driven; None: voltage
    reference: np.ndarray | None = None
    meta: dict = field(default_factory=dict, repr=False)
    #: noise-free channels of a synthetic recording (``smaexp.ident.synthetic``), by name
    truth: dict = field(default_factory=dict, repr=False)

    @property
    def dts(self) -> np.ndarray:
        return np.diff(self.t)

    @property
    def n(self) -> int:
        return len(self.t)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.n else 0.0

    @property
    def dt(self) -> float:
        """Median step (s)."""
        return float(np.median(self.dts))


def _column(table, name: str):
    return table.column(name).to_numpy().astype(np.float64) if name in table.column_names else None


def _supply(table, meta: dict, override: float | None, run_dir: Path) -> float | None:
    if override is not None:
        return float(override)
    v = meta.get("supply_v")
    if v is None:
        md = table.schema.metadata or {}
        raw = md.get(b"smaexp.supply_v")
        v = raw.decode() if raw is not None else None
    if v is None:
        return None
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise DataFileError(f"supply_v in the run's metadata is not a number: {v!r}",
                            file=str(run_dir)) from None
    if not (math.isfinite(v) and v > 0):
        raise DataFileError(f"supply_v in the run's metadata must be > 0 V, got {v}", file=str(run_dir))
    return v


def _read(ref: str, data_root, supply_v: float | None, need: tuple[str, ...]) -> Recording:
    run_dir = find_run(data_root, str(ref))
    meta = store.read_meta(run_dir)
    table = store.read_signals_table(run_dir)
    missing = [c for c in need if c not in table.column_names]
    if missing:
        raise DataFileError(f"run has no {' or '.join(missing)} column (columns: "
                            + ", ".join(table.column_names) + ")", file=str(run_dir))
    t = _column(table, "t")
    if len(t) < 3:
        raise DataFileError(f"run has {len(t)} samples; a fit needs at least 3", file=str(run_dir))
    d = np.diff(t)
    if not (np.all(np.isfinite(t)) and np.all(d > 0)):
        bad = int(np.argmax(~(np.isfinite(d) & (d > 0)))) + 1
        raise DataFileError(f"time must be finite and strictly increasing (row {bad})",
                            file=str(run_dir))
    cols = table.column_names
    if "duty" in cols:
        supply = _supply(table, meta, supply_v, run_dir)
        if supply is None:
            raise DataFileError("run has a duty channel but no supply voltage in its metadata; "
                                "give it with --supply-v", file=str(run_dir))
        kind, drive = "duty", _column(table, "duty")
    elif "voltage" in cols:
        kind, drive, supply = "voltage", _column(table, "voltage"), None
    else:
        kind, drive, supply = None, None, None
    position = _column(table, "displacement")
    ok = _column(table, "link_ok")
    if position is not None and ok is not None:  # a live rig's held rows (a lost or garbled
        position = np.where(ok > 0.5, position, np.nan)  # sample): no measurement, left out
    return Recording(name=str(meta.get("name") or run_dir.name), run_id=run_dir.name,
                     run_dir=run_dir, t=t - t[0], position=position,
                     drive=drive, drive_kind=kind, supply_v=supply,
                     reference=_column(table, "reference"), meta=meta)


def load_open_loop(ref: str, data_root="data", supply_v: float | None = None) -> Recording:
    """An open-loop run (t, duty or voltage, displacement) by id, prefix/suffix, name or folder."""
    rec = _read(ref, data_root, supply_v, ("t", "displacement"))
    if rec.drive is None:
        raise DataFileError("run has neither a duty nor a voltage column: nothing drove the wire",
                            file=str(rec.run_dir))
    if not np.any(np.isfinite(rec.position)):
        raise DataFileError("run has no finite displacement sample", file=str(rec.run_dir))
    rec.drive = np.where(np.isfinite(rec.drive), rec.drive, 0.0)
    return rec


def load_training(ref: str, data_root="data", supply_v: float | None = None) -> Recording:
    """A run for a plant fit: open loop when it logged a drive (duty or voltage; a closed-loop
    run that did is fitted on that drive), else a closed-loop run (t, reference, displacement:
    ``drive`` is None, simulated under the controller)."""
    rec = _read(ref, data_root, supply_v, ("t", "displacement"))
    if not np.any(np.isfinite(rec.position)):
        raise DataFileError("run has no finite displacement sample", file=str(rec.run_dir))
    if rec.drive is not None:
        rec.drive = np.where(np.isfinite(rec.drive), rec.drive, 0.0)
        return rec
    if rec.reference is None or not np.any(np.isfinite(rec.reference)):
        raise DataFileError("run has neither a drive (duty or voltage column) nor a reference: "
                            "nothing drove the wire", file=str(rec.run_dir))
    return rec


def load_closed_loop(ref: str, data_root="data", supply_v: float | None = None) -> Recording:
    """A closed-loop run (t, reference, displacement; the drive if recorded)."""
    rec = _read(ref, data_root, supply_v, ("t", "reference", "displacement"))
    if not np.any(np.isfinite(rec.reference)):
        raise DataFileError("run has no finite reference sample", file=str(rec.run_dir))
    return rec
