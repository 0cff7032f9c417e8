"""The run's dataset on disk: the Parquet sink that writes it as the run goes and the merge of its
parts into ``signals.parquet`` (reading it back, whole or a row group at a time, is
:mod:`smaexp.store.reading`; its names are re-exported here).

Why parts: a Parquet file is readable only once its footer is written at close. A run that is
killed (SIGKILL, a crash, a power cut) must keep what it had. A simulated or replayed run (its
rows made again, bit for bit, from its spec) writes them once, into the dataset streamed as
the run goes, whose complete row groups are read back without the footer through the log
beside it (``signals.parts/part-00000.stream``: :mod:`smaexp.store.salvage`; the second copy
was a quarter to a third of a 601 s simulated run's end-to-end time). A live rig's rows go,
besides, into small complete part files (``signals.parts/part-NNNNN.arrow``: Arrow IPC files,
uncompressed, as cheap to write as a copy of the rows: a third of an uncompressed Parquet
part's cost; ``part-NNNNN.parquet`` from earlier versions are read as well); the readers here
read the dataset or its parts. The same rows are streamed into the dataset itself as the run goes
(:class:`~smaexp.store.streamed.StreamedDataset`: row groups into a hidden temporary file that
the close completes and renames), so a run that closes has nothing to merge; :func:`compact`
turns parts into ``signals.parquet`` where the stream cannot (a stream that failed,
``smaexp runs --repair`` of a killed run). Memory: the sink holds one row group (a part is
written block by block, into a temporary file renamed once the part is full), the merge one
part and one row group, :func:`iter_signals` one row group; only :func:`read_signals_table`
(and :func:`load_signals`) hold the whole run.
"""

from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..protocols import Channel
from ..fileio import atomic_write
from .parts import PartWriter, is_parquet, part_files, part_name, pieces, read_part, rows_of, schema_of, stream_part_name, write_part  # noqa: F401,E501
from .reading import (PARTS, ROW_GROUP_ROWS, SIGNALS, channel_units, float_values, has_dataset,  # noqa: F401
                      iter_signals, last_value, load_signals, read_signals_table, signals_rows,
                      signals_schema)
from .kept import KeptColumns
from .streamed import GuardedStream, RowGroups, StreamedDataset, writer_options

#: the parts of a closed dataset while a thread removes them (a leftover is removed by the repair)
PARTS_DONE = ".signals.parts.done"
#: Parquet writer options of the dataset: no dictionary encoding (float samples rarely repeat:
#: pyarrow's dictionary attempt made writing 5x slower and the file 10 % larger)
WRITE_OPTIONS = {"use_dictionary": False}

# ---------------------------------------------------------------------------- writing

def arrow_schema(channels: Sequence[Channel], meta: Mapping[str, str] | None = None) -> pa.Schema:
    """Arrow schema of the dataset: float64 columns (boolean for a ``bool`` channel) with unit,
    role and description metadata."""
    fields = [pa.field(c.name, pa.bool_() if c.dtype == "bool" else pa.float64(), nullable=False,
                       metadata={"unit": c.unit, "role": c.role, "description": c.description})
              for c in channels]
    return pa.schema(fields, metadata={k: str(v) for k, v in (meta or {}).items()})


def f64_array(a: np.ndarray) -> pa.Array:
    """A float64 Arrow array of a 1-d numpy array, over its memory when it is contiguous
    float64 (else over a contiguous float64 copy). Not ``pa.array``: its first call imports
    pandas (0.4-0.6 s, and some 45 MB of a run's peak memory)."""
    a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1)
    return pa.Array.from_buffers(pa.float64(), len(a), [None, pa.py_buffer(a)])


def bool_array(a: np.ndarray) -> pa.Array:
    """A boolean Arrow array of a 1-d array of flags carried as floats: true where > 0.5 (NaN is
    false). Bit-packed by hand, not ``pa.array`` (see :func:`f64_array`)."""
    flags = np.asarray(a, dtype=np.float64).reshape(-1) > 0.5
    bits = np.packbits(flags, bitorder="little")
    return pa.Array.from_buffers(pa.bool_(), len(flags), [None, pa.py_buffer(bits)])


class ParquetSink:
    """The data-saving sink. Its errors are never swallowed: they stop the run (but for the
    streamed dataset's beside parts: the parts still hold every row, so a failing stream is
    dropped and the close merges the parts; a stream-only sink's stream is the record, and its
    errors stop the run).

    Rows arrive in blocks and go two ways (``stream_only``: the second alone, its row groups
    the record, written at least once per ``flush_interval_s``: a simulated or replayed run's,
    whose rows are made again from its spec; not with ``durable``):

    - **parts** (the run's record if it dies): each block goes at once into the part being
      written (a hidden temporary file), completed and renamed into place once it holds
      ``part_rows`` rows or ``flush_interval_s`` of wall time has passed since the last part
      (a killed process loses the unfinished part's rows); with ``durable`` each part is
      fsynced (a live rig's rows cannot be made again), else it is left to the OS (a
      simulated or replayed run's rows are made again, bit for bit, from its spec: a killed
      process keeps its parts, only a power cut may lose them);
    - **the dataset** itself, written as the run goes
      (:class:`~smaexp.store.streamed.StreamedDataset`): whole row groups into a hidden
      temporary file that ``close`` completes and renames into ``signals.parquet``, so the
      close merges nothing.

    ``keep``: columns held in memory (copies) while they fit in ``keep_bytes``, for the
    metrics at close (:attr:`kept`), so that they need not read the file back.
    ``background_cleanup``: the parts are removed by a thread after the close (:meth:`wait`).
    """

    def __init__(self, run_dir: Path, *, flush_interval_s: float = 1.0, part_rows: int = 200_000,
                 on_flush=None, durable: bool = True, keep: Sequence[str] = (),
                 keep_bytes: int = 32 * 2**20, background_cleanup: bool = False,
                 stream_only: bool = False):
        if stream_only and durable:
            raise ValueError("a durable sink writes parts: stream_only is for rows that can be made again")
        #: the rows written once, into the stream (the parts' folder holds it and its log), not
        #: also into Arrow parts (class docstring)
        self.stream_only = stream_only
        self.run_dir = Path(run_dir)
        self.flush_interval_s = flush_interval_s
        self.part_rows = part_rows
        self.on_flush = on_flush
        self.durable = durable
        self.rows_written = 0
        #: key/value pairs added to the compacted file's schema metadata (status, safety trip)
        self.extra_metadata: dict[str, str] = {}
        self._keep = list(keep)
        self._keep_bytes = keep_bytes
        self.background_cleanup = background_cleanup
        self._cleanup: threading.Thread | None = None

    def open(self, run_id: str, channels: Sequence[Channel], meta: Mapping[str, object]) -> None:
        self.schema = arrow_schema(channels, {"smaexp.run_id": run_id})
        self.names = [c.name for c in channels]
        self._flags = {c.name for c in channels if c.dtype == "bool"}
        (self.run_dir / PARTS).mkdir(exist_ok=True)
        self._part: PartWriter | None = None  # the part being written, block by block
        self._buffered = 0  # rows received and not in a complete part
        self._n_parts = 0
        self._last_flush = time.perf_counter()
        path = self.run_dir / PARTS / stream_part_name(0) if self.stream_only else None
        self._stream = GuardedStream(stream=StreamedDataset(
            self.run_dir, self.schema, sync=True, name=SIGNALS, row_group_rows=ROW_GROUP_ROWS,
            write_options=WRITE_OPTIONS, path=path, log=self.stream_only), strict=self.stream_only)
        keep = [n for n in self._keep if n in self.names]
        self._kept = KeptColumns(keep, self._keep_bytes) if keep else None

    def write(self, block: Mapping[str, np.ndarray]) -> None:
        arrays = [np.asarray(block[n], dtype=np.float64) for n in self.names]
        flags = self._flags
        table = pa.Table.from_arrays([bool_array(a) if n in flags else f64_array(a)
                                      for n, a in zip(self.names, arrays)], schema=self.schema)
        self._stream.add(table)  # first: a part that fails leaves its rows in the stream
        if self._kept is not None:
            self._kept.add(dict(zip(self.names, arrays)))
        if self.stream_only:
            self._counted()
        elif table.num_rows:
            self._write_part(table)
        if (self._part is not None and self._part.rows >= self.part_rows
                or time.perf_counter() - self._last_flush >= self.flush_interval_s):
            self.flush()

    def _counted(self) -> None:
        """A stream-only sink's counts: written = in complete row groups (the record)."""
        stream = self._stream.stream
        if stream is not None:
            self._counted_from(stream)

    def _write_part(self, table: pa.Table) -> None:
        """The block into the part being written (a new one if none is), at once: the sink holds
        no block (nor the compiled loop's buffer it views; held for a part of 200 000 rows, 20-24
        buffers were alive in a 601 s PI run, each first touched inside a block call). A part that
        cannot be written is dropped, its rows still counted: the stream has them."""
        self._buffered += table.num_rows  # received, not in a complete part
        try:
            if self._part is None:
                self._part = PartWriter(self.run_dir / PARTS / part_name(self._n_parts), self.schema,
                                        sync=self.durable)
            self._part.write(table)
        except BaseException:
            self._drop_part()
            raise

    def _drop_part(self) -> None:
        part, self._part = self._part, None
        if part is not None:
            part.discard()

    @property
    def kept(self) -> dict[str, np.ndarray] | None:
        """The ``keep`` columns of every row written, views of the sink's copies
        (:class:`~smaexp.store.kept.KeptColumns`; None if they outgrew ``keep_bytes``, or none
        was asked)."""
        return self._kept.columns() if self._kept is not None else None

    def flush(self) -> None:
        if self.stream_only:  # the rows gathered so far into a row group of their own
            self._stream.flush_pending()
            self._counted()
            self._last_flush = time.perf_counter()
            if self.on_flush is not None:
                self.on_flush(self)
            return
        part, self._part = self._part, None
        if part is not None:
            rows = part.close()  # (on an error it removes its temporary file)
            self._n_parts += 1
            self.rows_written += rows
            self._buffered -= rows
        self._last_flush = time.perf_counter()
        if self.on_flush is not None:
            self.on_flush(self)

    def close(self, status: str) -> int:
        """Write what is buffered and complete the dataset; returns its number of rows. The
        streamed file becomes ``signals.parquet`` if it holds every row written; otherwise (it
        failed, or the run's parts were written by another sink) the parts are merged."""
        md = {"smaexp.status": status, **self.extra_metadata}
        stream = self._stream.take()
        if self.stream_only and stream is not None:
            if not stream.broken:
                return self._close_stream(stream, md)
            self._abandon(stream)  # a write failed: its complete row groups are merged below
            stream = None
        if stream is not None:
            if stream.received and stream.received == self.rows_written + self._buffered:
                try:
                    rows = stream.finish(self.run_dir / SIGNALS, md)
                except BaseException:
                    stream.discard()
                    self.flush()  # the rows not yet in a part: nothing is lost
                    raise
                # the rows of the unfinished part are in the dataset: the part is not completed
                self.rows_written = rows
                self._drop_part()
                self._buffered = 0
                self._remove_parts()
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

    def _close_stream(self, stream: StreamedDataset, md: Mapping[str, str]) -> int:
        """A stream-only sink's close: the stream completed into ``signals.parquet``. If that
        fails the stream stays in the parts' folder as the record (its complete row groups)."""
        try:
            rows = stream.finish(self.run_dir / SIGNALS, md)
        except BaseException:
            self._abandon(stream)
            raise
        self.rows_written, self._buffered = rows, 0
        self._remove_parts()
        return rows

    def _counted_from(self, stream: StreamedDataset) -> None:
        self.rows_written, self._buffered = stream.rows, stream.received - stream.rows

    def _abandon(self, stream: StreamedDataset) -> None:
        """A stream-only sink's stream left as the record (no footer), its rows counted."""
        stream.abandon()
        self._counted_from(stream)

    def _remove_parts(self) -> None:
        """Remove the parts (the dataset holds their rows); with ``background_cleanup`` in a
        thread (deleting a few hundred MB of files takes tens of milliseconds the close can
        spend on the metrics), after renaming them out of the way so that nothing reads them as
        the run's record; :meth:`wait` joins the thread."""
        parts = self.run_dir / PARTS
        done = self.run_dir / PARTS_DONE
        if not self.background_cleanup:
            shutil.rmtree(parts, ignore_errors=True)
            return
        try:
            parts.rename(done)
        except OSError:
            shutil.rmtree(parts, ignore_errors=True)
            return
        self._cleanup = threading.Thread(target=shutil.rmtree, args=(done,), kwargs={"ignore_errors": True},
                                         daemon=True, name="parts-cleanup")
        self._cleanup.start()

    def wait(self) -> None:
        """Wait until the parts of a closed dataset are removed."""
        cleanup, self._cleanup = self._cleanup, None
        if cleanup is not None:
            cleanup.join()

    def discard_stream(self) -> None:
        """Drop the streamed file (the run ends without a close: its parts are the record); a
        stream-only sink's stream is the record: it is left as it is, without its footer."""
        if self.stream_only:
            stream = self._stream.take()
            if stream is not None:
                self._abandon(stream)
            return
        self._stream.discard()


#: the bytes of a row group of a wide table (the weights: 1 + K(K+1)/2 columns for KP), whose
#: row groups of ROW_GROUP_ROWS rows would be some 100 MB that the merge holds in memory
ROW_GROUP_BYTES = 4 * 2**20


def rows_per_group(n_columns: int) -> int:
    """Rows of a row group of ``n_columns`` float64 columns: ROW_GROUP_ROWS, or fewer so that
    a group holds at most ROW_GROUP_BYTES (at least 1024 rows)."""
    return int(min(ROW_GROUP_ROWS, max(1024, ROW_GROUP_BYTES // (8 * max(n_columns, 1)))))


def compact(run_dir: Path, metadata: Mapping[str, str] | None = None, *,
            parts_dir: str = PARTS, target: str = SIGNALS,
            row_group_rows: int = ROW_GROUP_ROWS) -> int | None:
    """Merge the part files of ``parts_dir`` into ``target`` (atomically), remove the parts,
    and return the number of rows written (None if there were no parts).

    The merge streams: one part at a time goes into a ``pq.ParquetWriter`` writing row groups
    of ``row_group_rows`` rows (the last one shorter), so memory holds at most one piece of a part (a
    record batch, a row group) and one
    row group whatever the run's length. The file is written under a temporary name and renamed
    into place only once complete; the parts are removed only after that, so an interrupted
    merge leaves the parts as they were and no ``target`` that looks complete. The schema (and
    its metadata) is the first part's, with ``metadata`` added.
    """
    run_dir = Path(run_dir)
    parts_path = run_dir / parts_dir
    parts = part_files(parts_path)
    if not parts:
        if parts_path.is_dir():
            shutil.rmtree(parts_path, ignore_errors=True)
        return None
    schema = schema_of(parts[0])
    if metadata:
        md = dict(schema.metadata or {})
        md.update({k.encode(): str(v).encode() for k, v in metadata.items()})
        schema = schema.with_metadata(md)
    rows = 0

    def write(tmp: str) -> None:
        nonlocal rows
        groups = RowGroups(row_group_rows)
        writer: pq.ParquetWriter | None = None

        def put(table: pa.Table | None) -> None:
            nonlocal rows, writer
            if table is not None:
                if writer is None:  # the columns' codecs from the first row group, as the stream's
                    writer = pq.ParquetWriter(tmp, schema, **writer_options(table, WRITE_OPTIONS))
                writer.write_table(table, row_group_size=row_group_rows)
                rows += table.num_rows

        try:
            for part in parts:  # a piece at a time: memory holds one and a row group (a
                for piece in pieces(part):  # stream-only run's one part may be the whole run)
                    put(groups.add(piece))
            put(groups.rest())
            if writer is None:  # parts without a row
                writer = pq.ParquetWriter(tmp, schema, **WRITE_OPTIONS)
        finally:
            if writer is not None:
                writer.close()

    atomic_write(run_dir / target, write)
    shutil.rmtree(parts_path, ignore_errors=True)
    return rows
