"""Run folders, the Parquet dataset, meta.json and the catalog of runs.

Layout of one run (``<data>/runs/<run_id>/``)::

    signals.parquet     the dataset (a simulated or replayed run's written as the run goes as
                        signals.parts/part-00000.stream, a live rig's under a hidden temporary
                        name, .signals.parquet.stream.tmp; renamed when the run closes)
    signals.parts/      the record of a run that dies, written at least once a second of wall
                        time: a simulated or replayed run's streamed dataset and its log (its
                        complete row groups read without the footer, store.salvage); a live
                        rig's part-NNNNN.arrow, each a complete Arrow IPC file (.parquet from
                        earlier versions, read too); removed once signals.parquet is in place
    spec.yaml           the resolved spec
    meta.json           identity, status, provenance, timing, metrics (atomic rewrites)
    models/             model files a run produced
    weights.parquet     an adaptive controller's weights (streamed and renamed as the dataset,
                        from .weights.parquet.stream.tmp; weights.parts/ as signals.parts/)

The dataset itself (the Parquet sink, the merge of the parts, reading it a row group at a
time) is :mod:`smaexp.store.dataset`; its names are re-exported here.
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

from ..errors import DataFileError, RunNotFound
from ..fileio import atomic_write_json
from .dataset import (PARTS, PARTS_DONE, ROW_GROUP_ROWS, SIGNALS, ParquetSink, arrow_schema,  # noqa: F401
                      channel_units, compact, iter_signals, load_signals, read_signals_table,
                      signals_rows, signals_schema)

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


# ---------------------------------------------------------------------------- reading runs

def read_meta(run_dir: Path) -> dict[str, Any]:
    path = Path(run_dir) / META
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataFileError("run folder has no meta.json", file=str(run_dir)) from None
    except (OSError, ValueError) as exc:
        raise DataFileError(f"meta.json is unreadable ({exc})", file=str(path)) from None
    if not isinstance(meta, dict):
        raise DataFileError(f"meta.json is unreadable (a JSON {type(meta).__name__}, not an object)",
                            file=str(path))
    return meta


def write_meta(run_dir: Path, meta: Mapping[str, Any], *, sync: bool = True) -> None:
    """Rewrite meta.json atomically (``sync``: fsynced; a heartbeat of a run whose rows can be
    made again need not wait for the disk)."""
    atomic_write_json(Path(run_dir) / META, meta, sync=sync)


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


def list_runs(data_root: str | os.PathLike) -> list[dict[str, Any]]:
    """Every run folder under ``<data>/runs`` with its meta (status made effective), oldest first."""
    root = runs_dir(data_root)
    out = []
    if not root.is_dir():
        return out
    for d in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        try:
            meta = read_meta(d)
        except DataFileError as err:
            meta = {"status": "broken", "reason": err.message}  # the run id names the folder
        meta = dict(meta)
        if meta.get("run_id") not in (None, d.name):  # a copied or renamed folder: listed by its own id
            meta["meta_run_id"] = meta["run_id"]
        meta["run_id"] = d.name
        meta["status"] = effective_status(meta)
        meta["path"] = str(d)
        out.append(meta)
    # folder names sort by the second a run started; within a second, the meta's start time
    out.sort(key=lambda m: (Path(m["path"]).name[:15], str(m.get("start_time") or ""), Path(m["path"]).name))
    return out


def find_matching_run(data_root: str | os.PathLike, spec_hash: str, seed: int,
                      catalog: Sequence[Mapping[str, Any]] | None = None) -> Path | None:
    """The latest completed run with this seed and spec hash (:func:`smaexp.store.provenance.spec_hash`:
    the resolved spec and the contents of the files it names). ``catalog``: the runs'
    metas (:func:`list_runs`, oldest first) if already read."""
    best = None
    for meta in (list_runs(data_root) if catalog is None else catalog):
        if meta.get("status") != "completed" or meta.get("seed") != seed:
            continue
        d = Path(meta["path"])
        if meta.get("spec_hash") == spec_hash and (d / SIGNALS).exists():
            best = d  # list_runs is oldest first: keep the latest
    return best
