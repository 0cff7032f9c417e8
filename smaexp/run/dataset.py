"""The run's dataset on disk: the Parquet sink that writes it as the run goes, the merge of its
parts into ``signals.parquet``, and reading it back (whole, or a row group at a time).

Why parts: a Parquet file is readable only once its footer is written at close. A run that is
killed (SIGKILL, a crash, a power cut) must keep what it had, so rows go first into small
complete part files (``signals.parts/part-NNNNN.parquet``); the readers here read either form,
and :func:`compact` turns parts into ``signals.parquet`` (at close, or later by
``smaexp runs --repair``). Memory: the sink holds at most ``part_rows`` rows, the merge one part
and one row group, :func:`iter_signals` one row group; only :func:`read_signals_table` (and
:func:`load_signals`) hold the whole run.
"""

from __future__ import annotations

import base64
import os
import shutil
import threading
import time
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import DataFileError
from ..protocols import Channel
from .files import _MODE, atomic_write, fsync_dir

SIGNALS = "signals.parquet"
PARTS = "signals.parts"
#: Parquet writer options of the dataset: no dictionary encoding (float samples rarely repeat:
#: pyarrow's dictionary attempt made writing 5x slower and the file 10 % larger)
WRITE_OPTIONS = {"use_dictionary": False}
#: the parts (read once by the merge, then removed) are not compressed: half the cost to write
#: and to read back
PART_OPTIONS = {**WRITE_OPTIONS, "compression": "none"}

# ---------------------------------------------------------------------------- writing

def arrow_schema(channels: Sequence[Channel], meta: Mapping[str, str] | None = None) -> pa.Schema:
    """Arrow schema of the dataset: float64 columns with unit, role and description metadata."""
    fields = [pa.field(c.name, pa.float64(), nullable=False,
                       metadata={"unit": c.unit, "role": c.role, "description": c.description})
              for c in channels]
    return pa.schema(fields, metadata={k: str(v) for k, v in (meta or {}).items()})


class ParquetSink:
    """The data-saving sink. Its errors are never swallowed: they stop the run.

    Rows arrive in blocks and go two ways:

    - **parts** (the run's record if it dies): a part file is written when ``part_rows`` rows
      are buffered or ``flush_interval_s`` of wall time has passed since the last part,
      whichever comes first; with ``durable`` each part is fsynced (a live rig's rows cannot
      be made again), else it is left to the OS (a simulated or replayed run's rows are made
      again, bit for bit, from its spec: a killed process keeps its parts, only a power cut
      may lose them);
    - **the dataset** itself, written as the run goes (:class:`_Streamed`): whole row groups
      into a hidden temporary file that ``close`` completes and renames into
      ``signals.parquet``, so the close merges nothing.

    ``keep``: columns held in memory (copies) while they fit in ``keep_bytes``, for the
    metrics at close (:attr:`kept`), so that they need not read the file back.
    """

    def __init__(self, run_dir: Path, *, flush_interval_s: float = 1.0, part_rows: int = 200_000,
                 on_flush=None, durable: bool = True, keep: Sequence[str] = (),
                 keep_bytes: int = 32 * 2**20):
        self.run_dir = Path(run_dir)
        self.flush_interval_s = flush_interval_s
        self.part_rows = part_rows
        self.on_flush = on_flush
        self.durable = durable
        self.rows_written = 0
        self.last_t: float | None = None
        #: key/value pairs added to the compacted file's schema metadata (status, safety trip)
        self.extra_metadata: dict[str, str] = {}
        self._keep = list(keep)
        self._keep_bytes = keep_bytes

    def open(self, run_id: str, channels: Sequence[Channel], meta: Mapping[str, object]) -> None:
        self.schema = arrow_schema(channels, {"smaexp.run_id": run_id})
        self.names = [c.name for c in channels]
        (self.run_dir / PARTS).mkdir(exist_ok=True)
        self._tables: list[pa.Table] = []
        self._buffered = 0
        self._n_parts = 0
        self._last_flush = time.perf_counter()
        self._stream: _Streamed | None = _Streamed(self.run_dir, self.schema, sync=True)
        self._stream_lock = threading.Lock()
        keep = [n for n in self._keep if n in self.names]
        self._kept: dict[str, list[np.ndarray]] | None = {n: [] for n in keep} if keep else None
        self._kept_bytes = 0

    def write(self, block: Mapping[str, np.ndarray]) -> None:
        arrays = [np.asarray(block[n], dtype=np.float64) for n in self.names]
        table = pa.Table.from_arrays([pa.array(a) for a in arrays], schema=self.schema)
        self._tables.append(table)
        self._buffered += table.num_rows
        with self._stream_lock:  # (a writer thread's, against discard_stream from the loop's)
            if self._stream is not None:
                self._stream.add(table)
        if self._kept is not None:
            self._keep_columns(dict(zip(self.names, arrays)))
        if self._buffered >= self.part_rows or time.perf_counter() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def _keep_columns(self, cols: Mapping[str, np.ndarray]) -> None:
        n = len(next(iter(cols.values())))
        self._kept_bytes += 8 * n * len(self._kept)
        if self._kept_bytes > self._keep_bytes:
            self._kept = None  # too long a run: the metrics read the file a row group at a time
            return
        for name, parts in self._kept.items():
            parts.append(np.array(cols[name], dtype=np.float64))  # a copy: the block is not ours

    @property
    def kept(self) -> dict[str, np.ndarray] | None:
        """The ``keep`` columns of every row written (None if they outgrew ``keep_bytes``, or
        none was asked)."""
        if self._kept is None:
            return None
        return {n: (np.concatenate(p) if p else np.empty(0)) for n, p in self._kept.items()}

    def flush(self) -> None:
        if self._buffered:
            table = pa.concat_tables(self._tables)
            part = self.run_dir / PARTS / f"part-{self._n_parts:05d}.parquet"
            atomic_write(part, lambda tmp: pq.write_table(table, tmp, **PART_OPTIONS), sync=self.durable)
            self._n_parts += 1
            self.rows_written += table.num_rows
            self.last_t = float(table.column("t")[table.num_rows - 1].as_py()) if "t" in self.names \
                else self.last_t
            self._tables.clear()
            self._buffered = 0
        self._last_flush = time.perf_counter()
        if self.on_flush is not None:
            self.on_flush(self)

    def close(self, status: str) -> int:
        """Write what is buffered and complete the dataset; returns its number of rows. The
        streamed file becomes ``signals.parquet`` if it holds every row written; otherwise (it
        failed, or the run's parts were written by another sink) the parts are merged."""
        md = {"smaexp.status": status, **self.extra_metadata}
        with self._stream_lock:
            stream, self._stream = self._stream, None
        if stream is not None:
            if stream.received and stream.received == self.rows_written + self._buffered:
                try:
                    rows = stream.finish(self.run_dir / SIGNALS, md)
                except BaseException:
                    stream.discard()
                    self.flush()  # the rows not yet in a part: nothing is lost
                    raise
                # the rows buffered for a part are in the dataset: no part is written for them
                self.rows_written = rows
                self._tables.clear()
                self._buffered = 0
                shutil.rmtree(self.run_dir / PARTS, ignore_errors=True)
                return rows
            stream.discard()
        self.flush()
        rows = compact(self.run_dir, md)
        if rows is not None:
            return rows
        target = self.run_dir / SIGNALS
        if target.exists():
            return signals_rows(self.run_dir)
        # not one row (a component failed at once): an empty dataset with the run's columns
        empty = self.schema.empty_table()
        table = empty.replace_schema_metadata({**(empty.schema.metadata or {}),
                                               **{k.encode(): str(v).encode() for k, v in md.items()}})
        atomic_write(target, lambda tmp: pq.write_table(table, tmp))
        return 0

    def discard_stream(self) -> None:
        """Drop the streamed file (the run ends without a close: its parts are the record)."""
        with self._stream_lock:
            stream, self._stream = self._stream, None
        if stream is not None:
            stream.discard()


class _Streamed:
    """``signals.parquet`` written as the run goes: rows gathered into row groups of
    :data:`ROW_GROUP_ROWS` (the last one shorter, as :func:`compact` writes them) and written
    to ``.signals.parquet.stream.tmp`` beside it; the schema's metadata (status, trip) is
    stored by :meth:`finish`, which fsyncs the file and renames it into place. With ``sync``
    a thread fdatasyncs the file after every row group (:class:`_Syncer`), so that the fsync at
    the end (before the rename: a file that looks complete is complete) has little left to
    wait for (measured: 0.13 s for a 44 MB dataset without it). A file left
    by a killed run has no footer and a hidden name; ``smaexp runs --repair`` removes it and
    merges the parts."""

    SUFFIX = ".stream.tmp"

    def __init__(self, run_dir: Path, schema: pa.Schema, *, sync: bool):
        self.path = Path(run_dir) / f".{SIGNALS}{self.SUFFIX}"
        self.schema = schema
        self.sync = sync
        self.rows = 0       # written into row groups
        self.received = 0   # given to add()
        self._pending: list[pa.Table] = []
        self._n_pending = 0
        # the Arrow schema (field units, the run's metadata) is stored at the end, with the
        # status only known then (pyarrow restores it from the footer's ARROW:schema key)
        self._writer = pq.ParquetWriter(self.path, schema, store_schema=False, **WRITE_OPTIONS)
        self._fd = os.open(self.path, os.O_RDONLY)
        self._syncer: _Syncer | None = _Syncer(self._fd) if sync else None

    def add(self, table: pa.Table) -> None:
        self.received += table.num_rows
        self._pending.append(table)
        self._n_pending += table.num_rows
        if self._n_pending >= ROW_GROUP_ROWS:
            merged = pa.concat_tables(self._pending)
            whole = (self._n_pending // ROW_GROUP_ROWS) * ROW_GROUP_ROWS
            self._write(merged.slice(0, whole))
            rest = merged.slice(whole)
            self._pending, self._n_pending = ([rest] if rest.num_rows else []), rest.num_rows

    def _write(self, table: pa.Table) -> None:
        self._writer.write_table(table, row_group_size=ROW_GROUP_ROWS)
        self.rows += table.num_rows
        if self._syncer is not None:
            self._syncer.poke()

    def finish(self, target: Path, metadata: Mapping[str, str]) -> int:
        if self._n_pending:
            self._write(pa.concat_tables(self._pending))
            self._pending, self._n_pending = [], 0
        md = dict(self.schema.metadata or {})
        md.update({k.encode(): str(v).encode() for k, v in metadata.items()})
        final = self.schema.with_metadata(md)
        # as pyarrow itself stores a schema: its metadata as key/value pairs and the whole
        # (field metadata too) serialized under ARROW:schema
        self._writer.add_key_value_metadata(
            {**{k.decode(): v.decode() for k, v in md.items()},
             "ARROW:schema": base64.b64encode(final.serialize().to_pybytes()).decode()})
        self._writer.close()
        try:
            self._stop_syncer()
            os.fsync(self._fd)
        finally:
            os.close(self._fd)
        os.chmod(self.path, _MODE)
        os.replace(self.path, target)
        fsync_dir(target.parent)
        return self.rows

    def _stop_syncer(self) -> None:
        syncer, self._syncer = self._syncer, None
        if syncer is not None:
            syncer.stop()

    def discard(self) -> None:
        try:
            self._writer.close()
        except Exception:  # noqa: BLE001 - it is being thrown away
            pass
        self._stop_syncer()
        try:
            os.close(self._fd)
        except OSError:
            pass
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass


#: rows per row group of a compacted dataset: 65536 rows of a dozen float64 columns is ~6 MB,
#: the unit that readers (metrics, replay, the viewer) hold in memory at a time
ROW_GROUP_ROWS = 65536


def compact(run_dir: Path, metadata: Mapping[str, str] | None = None, *,
            parts_dir: str = PARTS, target: str = SIGNALS,
            row_group_rows: int = ROW_GROUP_ROWS) -> int | None:
    """Merge the part files of ``parts_dir`` into ``target`` (atomically), remove the parts,
    and return the number of rows written (None if there were no parts).

    The merge streams: one part at a time goes into a ``pq.ParquetWriter`` writing row groups
    of ``row_group_rows`` rows (the last one shorter), so memory holds at most one part and one
    row group whatever the run's length. The file is written under a temporary name and renamed
    into place only once complete; the parts are removed only after that, so an interrupted
    merge leaves the parts as they were and no ``target`` that looks complete. The schema (and
    its metadata) is the first part's, with ``metadata`` added.
    """
    run_dir = Path(run_dir)
    parts_path = run_dir / parts_dir
    parts = sorted(parts_path.glob("part-*.parquet")) if parts_path.is_dir() else []
    if not parts:
        if parts_path.is_dir():
            shutil.rmtree(parts_path, ignore_errors=True)
        return None
    schema = pq.read_schema(parts[0])
    if metadata:
        md = dict(schema.metadata or {})
        md.update({k.encode(): str(v).encode() for k, v in metadata.items()})
        schema = schema.with_metadata(md)
    rows = 0

    def write(tmp: str) -> None:
        nonlocal rows
        pending: list[pa.Table] = []
        n_pending = 0
        with pq.ParquetWriter(tmp, schema, **WRITE_OPTIONS) as writer:
            for part in parts:
                table = pq.read_table(part)
                pending.append(table)
                n_pending += table.num_rows
                if n_pending >= row_group_rows:
                    merged = pa.concat_tables(pending)
                    whole = (n_pending // row_group_rows) * row_group_rows
                    writer.write_table(merged.slice(0, whole), row_group_size=row_group_rows)
                    rest = merged.slice(whole)
                    pending, n_pending = ([rest] if rest.num_rows else []), rest.num_rows
                    rows += whole
            if n_pending:
                writer.write_table(pa.concat_tables(pending), row_group_size=row_group_rows)
                rows += n_pending

    atomic_write(run_dir / target, write)
    shutil.rmtree(parts_path, ignore_errors=True)
    return rows


class _Syncer:
    """fdatasync of one file in a thread of its own, once after each :meth:`poke` (pokes that
    come while it syncs are served by one more sync): the disk's wait is nobody's."""

    def __init__(self, fd: int):
        self._fd = fd
        self._poked = threading.Event()
        self._done = False
        self._thread = threading.Thread(target=self._work, daemon=True, name="dataset-sync")
        self._thread.start()

    def _work(self) -> None:
        while True:
            self._poked.wait()
            self._poked.clear()
            if self._done:
                return
            try:
                os.fdatasync(self._fd)
            except OSError:  # the final fsync (in the writer's thread) reports a real failure
                pass

    def poke(self) -> None:
        self._poked.set()

    def stop(self) -> None:
        self._done = True
        self._poked.set()
        self._thread.join()


# ---------------------------------------------------------------------------- reading

def _dataset_files(run_dir: Path) -> list[Path]:
    """``[signals.parquet]``, or the parts of a run that was not compacted; [] if neither."""
    target = run_dir / SIGNALS
    if target.exists():
        return [target]
    return sorted((run_dir / PARTS).glob("part-*.parquet"))


def _corrupt(exc: Exception, file: Path) -> DataFileError:
    return DataFileError(f"dataset is corrupt or truncated ({str(exc).splitlines()[0]})", file=str(file))


def read_signals_table(run_dir: Path) -> pa.Table:
    """The run's dataset as an Arrow table: ``signals.parquet``, or the parts of a dead run.
    Holds the whole run in memory; :func:`iter_signals` reads it a row group at a time."""
    run_dir = Path(run_dir)
    files = _dataset_files(run_dir)
    try:
        if files:
            return pa.concat_tables([pq.read_table(p) for p in files])
    except (OSError, pa.ArrowException) as exc:
        raise _corrupt(exc, run_dir / SIGNALS) from None
    raise DataFileError("run has no dataset (no signals.parquet and no parts)", file=str(run_dir))


def signals_schema(run_dir: Path) -> pa.Schema:
    """The dataset's schema (columns, units, metadata), read from a file footer only."""
    run_dir = Path(run_dir)
    files = _dataset_files(run_dir)
    if not files:
        raise DataFileError("run has no dataset (no signals.parquet and no parts)", file=str(run_dir))
    try:
        return pq.read_schema(files[0])
    except (OSError, pa.ArrowException) as exc:
        raise _corrupt(exc, files[0]) from None


def signals_rows(run_dir: Path) -> int:
    """The dataset's number of rows, from the file footers (0 if there is no dataset)."""
    try:
        return sum(pq.ParquetFile(p).metadata.num_rows for p in _dataset_files(Path(run_dir)))
    except (OSError, pa.ArrowException) as exc:
        raise _corrupt(exc, Path(run_dir) / SIGNALS) from None


def last_value(run_dir: Path, column: str) -> float:
    """The last row's value of ``column`` (reads one row group); NaN if there are no rows."""
    for path in reversed(_dataset_files(Path(run_dir))):
        try:
            f = pq.ParquetFile(path)
            for g in reversed(range(f.metadata.num_row_groups)):
                if f.metadata.row_group(g).num_rows:
                    col = f.read_row_group(g, columns=[column]).column(0)
                    return float(col[len(col) - 1].as_py())
        except (OSError, pa.ArrowException) as exc:
            raise _corrupt(exc, path) from None
    return float("nan")


def iter_signals(run_dir: Path, columns: Sequence[str] | None = None,
                 batch_rows: int = ROW_GROUP_ROWS):
    """The run's dataset in order, as dicts of float64 numpy arrays (``columns``, default all),
    at most ``batch_rows`` rows each: memory holds one row group whatever the run's length.
    Reads ``signals.parquet`` or the parts of a dead run.

    Row group by row group (``read_row_group``), not ``ParquetFile.iter_batches``: with
    pyarrow 26 the latter keeps every batch it has read allocated until it is exhausted
    (measured: 155 MB of Arrow memory for 3 columns of 6 M rows, against 8 MB this way)."""
    run_dir = Path(run_dir)
    files = _dataset_files(run_dir)
    if not files:
        raise DataFileError("run has no dataset (no signals.parquet and no parts)", file=str(run_dir))
    cols = list(columns) if columns else None
    for path in files:
        try:
            f = pq.ParquetFile(path)
            for g in range(f.metadata.num_row_groups):
                table = f.read_row_group(g, columns=cols)
                for batch in table.to_batches(max_chunksize=batch_rows):
                    yield {name: batch.column(i).to_numpy(zero_copy_only=False)
                           for i, name in enumerate(batch.schema.names)}
        except (OSError, pa.ArrowException) as exc:
            raise _corrupt(exc, path) from None


def load_signals(run_dir: Path):
    """The run's dataset as a pandas DataFrame."""
    return read_signals_table(run_dir).to_pandas()


def channel_units(table: pa.Table | pa.Schema) -> dict[str, str]:
    """Column name -> unit, from a dataset's (table's or schema's) field metadata."""
    out = {}
    for f in (table if isinstance(table, pa.Schema) else table.schema):
        md = f.metadata or {}
        out[f.name] = md.get(b"unit", b"").decode()
    return out
