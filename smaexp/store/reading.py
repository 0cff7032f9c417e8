"""Reading a run's dataset back: ``signals.parquet``, or the parts of a run that did not close (a
live rig's Arrow parts, a simulated run's streamed part: :mod:`smaexp.store.salvage`), whole or
a row group at a time. Written by :mod:`smaexp.store.dataset`."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import DataFileError
from .parts import is_parquet, part_files, pieces, read_part, rows_of, schema_of

SIGNALS = "signals.parquet"
PARTS = "signals.parts"
#: rows per row group of a compacted dataset: 65536 rows of a dozen float64 columns is ~6 MB,
#: the unit that readers (metrics, replay, the viewer) hold in memory at a time
ROW_GROUP_ROWS = 65536


def float_values(arr: pa.Array) -> np.ndarray:
    """A numeric Arrow array as float64 numpy (read-only, over the Arrow memory where it can;
    nulls read as NaN). Not ``Array.to_numpy``: with pyarrow 2x its first call imports pandas,
    which the run's close (metrics from the file of a long run) paid with 45 MB of peak memory
    and half a second."""
    if arr.type != pa.float64():
        arr = arr.cast(pa.float64())
    n = len(arr)
    bufs = arr.buffers()
    if n == 0 or bufs[1] is None:
        out = np.full(n, np.nan)
    else:
        out = np.frombuffer(bufs[1], dtype=np.float64, count=n, offset=arr.offset * 8)
    if arr.null_count and bufs[1] is not None:
        bits = np.unpackbits(np.frombuffer(bufs[0], dtype=np.uint8), bitorder="little")
        out = np.where(bits[arr.offset:arr.offset + n].astype(bool), out, np.nan)
    out.flags.writeable = False
    return out



# ---------------------------------------------------------------------------- reading

def _dataset_files(run_dir: Path) -> list[Path]:
    """``[signals.parquet]``, or the parts of a run that was not compacted; [] if neither."""
    target = run_dir / SIGNALS
    if target.exists():
        return [target]
    return part_files(run_dir / PARTS)


def has_dataset(run_dir: Path) -> bool:
    """Whether the run has ``signals.parquet`` or parts of it."""
    return bool(_dataset_files(Path(run_dir)))


def _corrupt(exc: Exception, file: Path) -> DataFileError:
    return DataFileError(f"dataset is corrupt or truncated ({str(exc).splitlines()[0]})", file=str(file))


def read_signals_table(run_dir: Path) -> pa.Table:
    """The run's dataset as an Arrow table: ``signals.parquet``, or the parts of a dead run.
    Holds the whole run in memory; :func:`iter_signals` reads it a row group at a time."""
    run_dir = Path(run_dir)
    files = _dataset_files(run_dir)
    try:
        if files:
            return pa.concat_tables([read_part(p) for p in files])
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
        return schema_of(files[0])
    except (OSError, pa.ArrowException) as exc:
        raise _corrupt(exc, files[0]) from None


def signals_rows(run_dir: Path) -> int:
    """The dataset's number of rows, from the file footers (0 if there is no dataset)."""
    try:
        return sum(rows_of(p) for p in _dataset_files(Path(run_dir)))
    except (OSError, pa.ArrowException) as exc:
        raise _corrupt(exc, Path(run_dir) / SIGNALS) from None


def last_value(run_dir: Path, column: str) -> float:
    """The last row's value of ``column`` (reads one row group); NaN if there are no rows."""
    for path in reversed(_dataset_files(Path(run_dir))):
        try:
            if is_parquet(path):
                f = pq.ParquetFile(path)
                pieces = (f.read_row_group(g, columns=[column]) for g in reversed(range(f.metadata.num_row_groups))
                          if f.metadata.row_group(g).num_rows)
            else:
                pieces = (t for t in [read_part(path, [column])] if t.num_rows)
            for piece in pieces:
                col = piece.column(0)
                return float(col[len(col) - 1].as_py())
        except (OSError, pa.ArrowException) as exc:
            raise _corrupt(exc, path) from None
    return float("nan")


def iter_signals(run_dir: Path, columns: Sequence[str] | None = None,
                 batch_rows: int = ROW_GROUP_ROWS):
    """The run's dataset in order, as dicts of float64 numpy arrays (``columns``, default all),
    at most ``batch_rows`` rows each: memory holds one row group whatever the run's length.
    Reads ``signals.parquet`` or the parts of a dead run (a record batch at a time).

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
            for table in pieces(path, cols):
                for batch in table.to_batches(max_chunksize=batch_rows):
                    yield {name: float_values(batch.column(i))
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
