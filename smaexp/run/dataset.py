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

import shutil
import time
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import DataFileError
from ..protocols import Channel
from .files import atomic_write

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
            atomic_write(part, lambda tmp: pq.write_table(table, tmp, **PART_OPTIONS))
            self._n_parts += 1
            self.rows_written += table.num_rows
            self.last_t = float(self._blocks[-1]["t"][-1])
            self._blocks.clear()
            self._buffered = 0
        self._last_flush = time.perf_counter()
        if self.on_flush is not None:
            self.on_flush(self)

    def close(self, status: str) -> int:
        """Write what is buffered and merge the parts; returns the dataset's number of rows."""
        self.flush()
        md = {"smaexp.status": status, **self.extra_metadata}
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
