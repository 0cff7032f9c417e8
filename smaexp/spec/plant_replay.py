"""Spec section ``plant: {kind: replay, ...}``: a recorded run replayed as the plant.

Example::

    plant:
      kind: replay
      run: 20240101-120000-hot-wire-1a2b3c   # run id, prefix/suffix, folder, or name (hot-wire~1)
      data: /lab/data                         # optional: data root that holds runs/
      resample: exact                         # exact | linear | hold (required)

or, a data file imported on the fly (not stored)::

    plant:
      kind: replay
      file: recordings/hot_wire.csv           # relative to the spec file's folder
      column_map: {t: time, displacement: pos}
      units: {t: ms, displacement: m}
      resample: linear

``data`` defaults to the data root of the run being made (``smaexp run --data``, default
``./data``); a relative ``data`` is taken from the current folder. ``run:`` may also be a path to a run folder. ``resample`` has no default: how
the recording meets the spec's ``dt`` must be said (see :mod:`smaexp.plants.replay`). The
spec's ``duration`` must fit in the recording. The applied voltage is ignored.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

from pydantic import Field, model_validator

from ..errors import SmaexpError, UsageError
from ..plants.replay import ReplayError, ReplayPlant
from .base import Section

__all__ = ["ReplayPlantSection"]


class ReplayPlantSection(Section):
    """A stored run (``run:``) or a recording file (``file:``) replayed at the spec's ``dt``."""

    kind: Literal["replay"]
    run: str | None = Field(None, description="a stored run: id, unique prefix/suffix, run folder, or "
                            "name (NAME = its newest completed run, NAME@STATUS, NAME~N)")
    file: str | None = Field(None, description="CSV/Parquet/.mat recording, relative to the spec's folder")
    data: Optional[str] = Field(None, description="data root holding runs/ (for run:); null = the "
                                "run's own data root (`smaexp run --data`)")
    column_map: dict[str, str] = Field(default_factory=dict,
                                       description="file: only; canonical column -> column in the file")
    units: dict[str, str] = Field(default_factory=dict,
                                  description="file: only; canonical column -> unit in the file")
    resample: Literal["exact", "linear", "hold"] = Field(
        description="exact (step must equal dt) | linear | hold (zero-order)")

    @model_validator(mode="after")
    def _one_source(self):
        if (self.run is None) == (self.file is None):
            raise ValueError("give exactly one of run: (a stored run) or file: (a recording file)")
        if self.run is not None and (self.column_map or self.units):
            raise ValueError("column_map and units apply to file: only (a stored run is already canonical)")
        return self

    def make(self, loaded, path: tuple = ("plant",)) -> ReplayPlant:
        """Read the recording and build the plant for ``loaded.spec``'s dt and duration."""
        if self.run is not None:
            t, signals, units, source, where = self._read_run(loaded, path)
        else:
            t, signals, units, source, where = self._read_file(loaded, path)
        try:
            return ReplayPlant(t, signals, dt=loaded.spec.dt, resample=self.resample,
                               n_steps=loaded.spec.n_steps, units=units, source=source)
        except ReplayError as exc:
            key = {"resample": path + ("resample",), "duration": ("duration",)}.get(exc.key, where)
            raise loaded.error(str(exc), key) from None

    def _read_run(self, loaded, path):
        from ..run import store

        root = Path(self.data).expanduser() if self.data is not None else Path(
            getattr(loaded, "data_root", None) or "data")
        try:
            run_dir = store.find_run(root, self.run)
            table = store.read_signals_table(run_dir)
        except SmaexpError as exc:
            raise loaded.error(f"replay run: {exc}", path + ("run",)) from None
        units = store.channel_units(table)
        cols = {n: table.column(n).to_numpy() for n in table.column_names}
        if "t" not in cols:
            raise loaded.error(f"replay run {run_dir}: dataset has no t column", path + ("run",))
        return cols.pop("t"), cols, units, f"run {run_dir.name}", path + ("run",)

    def _read_file(self, loaded, path):
        from ..importer import read_recording

        file = loaded.resolve(self.file)
        try:
            rec = read_recording(file, self.column_map or None, self.units or None)
        except UsageError as exc:  # a bad column_map/units entry: point at that key
            key = "units" if str(exc.key or "").startswith("--unit") else "column_map"
            raise loaded.error(exc.message, path + (key,)) from None
        except SmaexpError as exc:
            raise loaded.error(f"replay file: {exc}", path + ("file",)) from None
        frame = rec.frame
        signals = {c: frame[c].to_numpy() for c in frame.columns if c != "t"}
        return frame["t"].to_numpy(), signals, rec.units, f"file {file.name}", path + ("file",)
