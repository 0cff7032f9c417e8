"""Run folders, the Parquet dataset, meta.json and the catalog of runs.

Layout of one run (``<data>/runs/<run_id>/``)::

    signals.parquet     the dataset (written when the run closes, from the parts below)
    signals.parts/      part-NNNNN.parquet, each a complete Parquet file, written while the run
                        goes (at least once a second of wall time); removed once compacted
    spec.yaml           the resolved spec
    meta.json           identity, status, provenance, timing, metrics (atomic rewrites)
    models/             model files a run produced

Why parts: a Parquet file is readable only once its footer is written at close. A run that is
killed (SIGKILL, a crash, a power cut) must keep what it had, so rows go first into small
complete part files; ``load_signals`` reads either form, and ``compact`` turns parts into
``signals.parquet`` (done at close, or later by ``smaexp runs --repair``).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import secrets
import shutil
import socket
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import DataFileError, RunNotFound, SmaexpError
from ..protocols import Channel
from .files import atomic_write, atomic_write_json

SIGNALS = "signals.parquet"
PARTS = "signals.parts"
META = "meta.json"
SPEC = "spec.yaml"

#: A run whose heartbeat is older than this (and whose process cannot be seen) is incomplete.
HEARTBEAT_STALE_S = 10.0


def runs_dir(data_root: str | os.PathLike) -> Path:
    return Path(data_root) / "runs"


def now_iso() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


def _slug(name: str) -> str:
    keep = [c if (c.isalnum() or c in "-_") else "-" for c in name.strip()]
    return ("".join(keep).strip("-") or "run")[:40]


def prepare_data_root(data_root: str | os.PathLike) -> Path:
    """Create ``<data>/runs`` and prove it is writable, before any loop starts."""
    root = runs_dir(data_root)
    for p in (Path(data_root), root):
        if p.exists() and not p.is_dir():
            raise DataFileError("is a file, expected the data folder (or a path where it can be made)",
                                file=str(p))
    try:
        root.mkdir(parents=True, exist_ok=True)
        probe = root / f".probe-{os.getpid()}-{secrets.token_hex(3)}"
        with open(probe, "wb") as f:
            f.write(b"\0" * 4096)
            f.flush()
            os.fsync(f.fileno())
        probe.unlink()
    except OSError as exc:
        raise DataFileError(f"data folder is not writable ({exc.strerror or exc})", file=str(root)) from None
    free = shutil.disk_usage(root).free
    if free < 16 * 2**20:
        raise DataFileError(f"data folder has only {free / 2**20:.1f} MiB free; need at least 16 MiB",
                            file=str(root))
    return root


def new_run_dir(data_root: str | os.PathLike, name: str) -> tuple[str, Path]:
    """Make a fresh, uniquely named run folder; safe against runs started at the same moment.

    The id is ``YYYYmmdd-HHMMSS-<name>-<6 hex>``; ``mkdir`` is exclusive, so two processes can
    never share a folder even if they drew the same random suffix.
    """
    root = prepare_data_root(data_root)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for _ in range(100):
        run_id = f"{stamp}-{_slug(name)}-{secrets.token_hex(3)}"
        path = root / run_id
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return run_id, path
    raise DataFileError("could not create a unique run folder", file=str(root))


# ---------------------------------------------------------------------------- the Parquet sink

def arrow_schema(channels: Sequence[Channel], meta: Mapping[str, str] | None = None) -> pa.Schema:
    """Arrow schema of the dataset: float64 columns with unit, role and description metadata."""
    fields = [pa.field(c.name, pa.float64(), nullable=False,
                       metadata={"unit": c.unit, "role": c.role, "description": c.description})
              for c in channels]
    return pa.schema(fields, metadata={k: str(v) for k, v in (meta or {}).items()})


class ParquetSink:
    """The data-saving sink. Its errors are never swallowed: they stop the run.

    Rows arrive in blocks; a part file is written when ``part_rows`` rows are buffered or
    ``flush_interval_s`` of wall time has passed since the last part, whichever comes first.
    ``close`` writes the remaining rows and compacts the parts into ``signals.parquet``.
    """

    def __init__(self, run_dir: Path, *, flush_interval_s: float = 1.0, part_rows: int = 200_000,
                 on_flush=None):
        self.run_dir = Path(run_dir)
        self.flush_interval_s = flush_interval_s
        self.part_rows = part_rows
        self.on_flush = on_flush
        self.rows_written = 0
        self.last_t: float | None = None
        #: key/value pairs added to the compacted file's schema metadata (status, safety trip)
        self.extra_metadata: dict[str, str] = {}

    def open(self, run_id: str, channels: Sequence[Channel], meta: Mapping[str, object]) -> None:
        self.schema = arrow_schema(channels, {"smaexp.run_id": run_id})
        self.names = [c.name for c in channels]
        (self.run_dir / PARTS).mkdir(exist_ok=True)
        self._blocks: list[Mapping[str, np.ndarray]] = []
        self._buffered = 0
        self._n_parts = 0
        self._last_flush = time.perf_counter()

    def write(self, block: Mapping[str, np.ndarray]) -> None:
        self._blocks.append(block)
        self._buffered += len(block["t"])
        if self._buffered >= self.part_rows or time.perf_counter() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        if self._buffered:
            cols = [pa.array(np.concatenate([np.asarray(b[n], dtype=np.float64) for b in self._blocks]))
                    for n in self.names]
            table = pa.Table.from_arrays(cols, schema=self.schema)
            part = self.run_dir / PARTS / f"part-{self._n_parts:05d}.parquet"
            atomic_write(part, lambda tmp: pq.write_table(table, tmp))
            self._n_parts += 1
            self.rows_written += table.num_rows
            self.last_t = float(self._blocks[-1]["t"][-1])
            self._blocks.clear()
            self._buffered = 0
        self._last_flush = time.perf_counter()
        if self.on_flush is not None:
            self.on_flush(self)

    def close(self, status: str) -> pa.Table | None:
        """Write what is buffered and merge the parts; returns the dataset as written."""
        self.flush()
        md = {"smaexp.status": status, **self.extra_metadata}
        table = compact(self.run_dir, md)
        target = self.run_dir / SIGNALS
        if table is None and not target.exists():  # not one row (a component failed at once)
            empty = self.schema.empty_table()
            table = empty.replace_schema_metadata({**(empty.schema.metadata or {}),
                                                   **{k.encode(): str(v).encode() for k, v in md.items()}})
            atomic_write(target, lambda tmp: pq.write_table(table, tmp))
        return table


def compact(run_dir: Path, metadata: Mapping[str, str] | None = None) -> pa.Table | None:
    """Merge ``signals.parts/`` into ``signals.parquet`` (atomically), remove the parts, and
    return the merged table (None if there were no parts)."""
    run_dir = Path(run_dir)
    parts_dir = run_dir / PARTS
    parts = sorted(parts_dir.glob("part-*.parquet")) if parts_dir.is_dir() else []
    target = run_dir / SIGNALS
    if not parts:
        if parts_dir.is_dir():
            shutil.rmtree(parts_dir, ignore_errors=True)
        return None
    tables = [pq.read_table(p) for p in parts]
    table = pa.concat_tables(tables)
    if metadata:
        md = dict(table.schema.metadata or {})
        md.update({k.encode(): str(v).encode() for k, v in metadata.items()})
        table = table.replace_schema_metadata(md)
    atomic_write(target, lambda tmp: pq.write_table(table, tmp, row_group_size=65536))
    shutil.rmtree(parts_dir, ignore_errors=True)
    return table


# ---------------------------------------------------------------------------- reading runs

def read_meta(run_dir: Path) -> dict[str, Any]:
    path = Path(run_dir) / META
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataFileError("run folder has no meta.json", file=str(run_dir)) from None
    except (OSError, ValueError) as exc:
        raise DataFileError(f"meta.json is unreadable ({exc})", file=str(path)) from None


def write_meta(run_dir: Path, meta: Mapping[str, Any]) -> None:
    atomic_write_json(Path(run_dir) / META, meta)


def read_signals_table(run_dir: Path) -> pa.Table:
    """The run's dataset as an Arrow table: ``signals.parquet``, or the parts of a dead run."""
    run_dir = Path(run_dir)
    target = run_dir / SIGNALS
    try:
        if target.exists():
            return pq.read_table(target)
        parts = sorted((run_dir / PARTS).glob("part-*.parquet"))
        if parts:
            return pa.concat_tables([pq.read_table(p) for p in parts])
    except (OSError, pa.ArrowException) as exc:
        raise DataFileError(f"dataset is corrupt or truncated ({str(exc).splitlines()[0]})",
                            file=str(target)) from None
    raise DataFileError("run has no dataset (no signals.parquet and no parts)", file=str(run_dir))


def load_signals(run_dir: Path):
    """The run's dataset as a pandas DataFrame."""
    return read_signals_table(run_dir).to_pandas()


def channel_units(table: pa.Table) -> dict[str, str]:
    out = {}
    for f in table.schema:
        md = f.metadata or {}
        out[f.name] = md.get(b"unit", b"").decode()
    return out


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def effective_status(meta: Mapping[str, Any]) -> str:
    """The stored status, except that a ``running`` run whose process is gone is ``incomplete``.

    Detected, not guessed: on this host, a dead recorded pid marks it at once (and a heartbeat
    ten times ``HEARTBEAT_STALE_S`` old marks it even with a live pid, which is then a reused
    one); on another host, a heartbeat older than ``HEARTBEAT_STALE_S`` marks it.
    """
    status = meta.get("status", "unknown")
    if status != "running":
        return status
    proc = meta.get("process") or {}
    beat = meta.get("heartbeat_unix")
    stale = beat is None or (time.time() - float(beat)) > HEARTBEAT_STALE_S
    if proc.get("host") == socket.gethostname() and proc.get("pid"):
        if not _pid_alive(int(proc["pid"])):
            return "incomplete"
        return "incomplete" if (time.time() - float(beat or 0)) > 10 * HEARTBEAT_STALE_S else "running"
    return "incomplete" if stale else "running"


def repair(run_dir: Path) -> dict[str, Any]:
    """Close a run that left its rows in parts: merge them into ``signals.parquet``, score it.

    A run whose process died (``incomplete``) becomes ``aborted`` with a reason saying so and how
    many samples were recovered (its metrics cover those); an ``aborted`` or ``failed`` run (a
    second Ctrl-C, a full disk) keeps its status and reason. Either way the metrics are computed
    from the merged dataset, as a run's own close would, and ``repaired_time`` is set. Returns
    the new meta."""
    from .session import tracking_metrics

    run_dir = Path(run_dir)
    meta = read_meta(run_dir)
    status = effective_status(meta)
    if status in ("running", "completed") or not (run_dir / PARTS).is_dir():
        raise SmaexpError(f"run is {status} with no parts to merge: nothing to repair", file=str(run_dir))
    new_status = "aborted" if status == "incomplete" else status
    compact(run_dir, {"smaexp.status": new_status})
    try:
        table = read_signals_table(run_dir)
    except DataFileError:
        table = None
    n = table.num_rows if table is not None else 0
    note = (f"the run's process ended without closing the run (killed or crashed); repaired by "
            f"`smaexp runs --repair`: {n} samples recovered, metrics over those")
    if status == "incomplete":
        meta["reason"] = f"{meta['reason']}; {note}" if meta.get("reason") else note
    meta.update(status=new_status, n_samples=n, repaired_time=now_iso(),
                end_time=meta.get("end_time") or now_iso())
    if table is not None and n:
        unit = ((meta.get("columns") or {}).get("reference") or {}).get("unit", "")
        meta["metrics"] = tracking_metrics(table, meta, unit)
    write_meta(run_dir, meta)
    return meta


def list_runs(data_root: str | os.PathLike) -> list[dict[str, Any]]:
    """Every run folder under ``<data>/runs`` with its meta (status made effective), oldest first."""
    root = runs_dir(data_root)
    out = []
    if not root.is_dir():
        return out
    for d in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        try:
            meta = read_meta(d)
        except DataFileError:
            meta = {"run_id": d.name, "status": "broken"}
        meta = dict(meta)
        meta["status"] = effective_status(meta)
        meta["path"] = str(d)
        out.append(meta)
    # folder names sort by the second a run started; within a second, the meta's start time
    out.sort(key=lambda m: (Path(m["path"]).name[:15], str(m.get("start_time") or ""), Path(m["path"]).name))
    return out


def find_run(data_root: str | os.PathLike, ref: str) -> Path:
    """A run folder by id, unique id prefix or suffix, folder, or name (``NAME``: its newest
    completed run; ``NAME@STATUS``, ``NAME~N``): the grammar of :mod:`smaexp.run.refs`, which
    also tells listeners which run a name picked."""
    from .refs import resolve

    return resolve(data_root, ref).path
