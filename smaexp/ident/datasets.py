"""Stored runs and data files as columns for ``smaexp fit`` (nothing is written here)."""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..datafiles import SUFFIXES
from ..errors import DataFileError, UsageError

__all__ = ["Dataset", "load_dataset", "load_datasets"]


def _suggest(word: str, options) -> str:
    best = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.5)
    return f" (did you mean '{best[0]}'?)" if best else ""


@dataclass
class Dataset:
    """Columns of a stored run (``run_id`` set) or of a data file read on the fly (``file``).

    ``supply_v`` is the supply voltage a ``duty`` column switches (meta.json ``supply_v`` of an
    imported run, or ``--supply-v`` for a file), None without a duty.
    """

    name: str
    frame: pd.DataFrame
    units: dict[str, str]
    run_id: str | None = None
    run_dir: Path | None = None
    file: Path | None = None
    sha256: str | None = None
    supply_v: float | None = None
    meta: dict = field(default_factory=dict)

    def column(self, name: str, option: str) -> np.ndarray:
        """Column ``name`` as float64; UsageError (naming ``option``) if there is none."""
        if name not in self.frame.columns:
            cols = [str(c) for c in self.frame.columns]
            raise UsageError(f"{self.name} has no column '{name}'{_suggest(name, cols)}; columns: "
                             + ", ".join(cols), key=option)
        return self.frame[name].to_numpy(dtype=np.float64, na_value=np.nan)

    def times(self) -> np.ndarray:
        """The ``t`` column (s), finite and strictly increasing; DataFileError otherwise."""
        if "t" not in self.frame.columns:
            raise DataFileError("has no t column", file=self.name)
        t = self.frame["t"].to_numpy(dtype=np.float64)
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
            raise DataFileError("t column is not finite and strictly increasing", file=self.name)
        return t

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
                 column_map=None, units=None, supply_v: float | None = None, zero=None) -> Dataset:
    """A stored run (id, unique prefix/suffix, name, or run folder) or a data file
    (CSV/Parquet/.mat, read with :func:`smaexp.datafiles.recording.read_recording` and the reading
    options; not stored). The reading options apply to data files only."""
    from ..store import catalog as store
    from ..store.names import find_run
    from ..datafiles.recording import read_recording

    p = Path(ref)
    if p.is_file() or (p.suffix.lower() in SUFFIXES and not p.is_dir()):
        rec = read_recording(p, column_map, units, supply_v=supply_v, zero=zero)
        return Dataset(name=str(p), frame=rec.frame, units=rec.units, file=p.resolve(),
                       sha256=rec.info["source"]["sha256"], supply_v=rec.supply_v, meta=rec.info)
    given = [o for o, v in (("--map", column_map), ("--unit", units), ("--supply-v", supply_v),
                            ("--zero", zero)) if v]
    if given:
        raise UsageError(f"{given[0]} applies to data files only (a stored run is already canonical; "
                         f"'{ref}' is a run)", key=given[0])
    run_dir = find_run(data_root, str(ref))
    table = store.read_signals_table(run_dir)
    meta = store.read_meta(run_dir)
    supply = meta.get("supply_v")
    if supply is None and table.schema.metadata and b"smaexp.supply_v" in table.schema.metadata:
        supply = float(table.schema.metadata[b"smaexp.supply_v"])
    frame = table.to_pandas()
    if "link_ok" in frame:  # a live rig's held rows (a lost or garbled sample): no measurement
        held = ~(frame["link_ok"].to_numpy(dtype=np.float64) > 0.5)
        for name in ("displacement", "temperature"):
            if name in frame:
                frame.loc[held, name] = np.nan
    return Dataset(name=run_dir.name, frame=frame, units=store.channel_units(table),
                   run_id=run_dir.name, run_dir=run_dir, supply_v=supply, meta=meta)


def load_datasets(refs, data_root: str | os.PathLike = "data", **reading) -> list[Dataset]:
    """:func:`load_dataset` for each of ``refs``; the reading options go to data files only."""
    out = []
    for r in refs:
        is_file = Path(r).is_file() or Path(r).suffix.lower() in SUFFIXES
        out.append(load_dataset(r, data_root, **(reading if is_file else {})))
    return out
