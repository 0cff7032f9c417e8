"""The part files of a run's dataset (and of its weights): the record of a run that dies, written
as the run goes and merged or removed at its close (:mod:`smaexp.store.dataset`). A simulated or
replayed run's one part is its streamed dataset (``part-00000.stream``, read by
:mod:`smaexp.store.salvage`); a live rig's are Arrow IPC files.

A part is an Arrow IPC file (``part-NNNNN.arrow``, uncompressed): writing it is about a copy of
its rows (measured: 25 ms for 601 000 rows of the PI sine's 12 columns, against 70 ms for an
uncompressed Parquet part, which made the parts the writer thread's largest item). Parts
written by earlier versions (``part-NNNNN.parquet``) are read as well, so a run killed under
one is still repaired.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import pyarrow as pa
import pyarrow.parquet as pq

from ..fileio import StagedFile
from . import salvage

#: a part file's name: ``part-NNNNN`` and this (Arrow IPC file format, uncompressed)
PART_SUFFIX = ".arrow"
#: the parts' suffixes that are read (the Parquet parts of runs killed under earlier versions,
#: and a stream-only run's streamed part, read by :mod:`smaexp.store.salvage`)
_PART_SUFFIXES = (PART_SUFFIX, ".parquet", salvage.STREAM_SUFFIX)


def part_name(i: int) -> str:
    return f"part-{i:05d}{PART_SUFFIX}"


def stream_part_name(i: int) -> str:
    """A stream-only run's streamed part (:mod:`smaexp.store.salvage`)."""
    return f"part-{i:05d}{salvage.STREAM_SUFFIX}"


def part_files(parts_dir: Path) -> list[Path]:
    """The part files of ``parts_dir`` in the order written ([] if there is no such folder)."""
    parts_dir = Path(parts_dir)
    if not parts_dir.is_dir():
        return []
    return sorted((p for p in parts_dir.glob("part-*") if p.suffix in _PART_SUFFIXES
                   and (not salvage.is_stream(p) or salvage.has_record(p))), key=lambda p: p.name)


def write_part(path: Path, table: pa.Table, *, sync: bool) -> None:
    """``table`` as the part file ``path`` (atomically; fsynced with ``sync``)."""
    part = PartWriter(path, table.schema, sync=sync)
    try:
        part.write(table)
    except BaseException:
        part.discard()
        raise
    part.close()


class PartWriter:
    """A part file written a table at a time: each :meth:`write` goes into a hidden temporary
    file at once, so that nothing holds the tables (nor the buffers they view: the compiled
    loop's rows) until the part is full; :meth:`close` writes the IPC file's footer and renames
    the file into place (fsynced with ``sync``). The file is the one :func:`write_part` makes of
    the same tables concatenated (a record batch per table, or per chunk of one). A killed
    process leaves only the temporary file, which no reader takes for a part: the rows of an
    unfinished part are lost, as they were when the sink held them in memory."""

    def __init__(self, path: Path, schema: pa.Schema, *, sync: bool):
        self._staged = StagedFile(path, sync=sync)
        self._file = self._writer = None
        try:
            self._file = pa.OSFile(self._staged.tmp, "wb")
            self._writer = pa.ipc.new_file(self._file, schema)
        except BaseException:
            self.discard()
            raise
        self.rows = 0

    def write(self, table: pa.Table) -> None:
        self._writer.write_table(table)
        self.rows += table.num_rows

    def close(self) -> int:
        """Complete the part; returns its rows. On an error the temporary file is removed."""
        try:
            self._writer.close()
            self._file.close()
            self._staged.commit()
        except BaseException:
            self.discard()
            raise
        return self.rows

    def discard(self) -> None:
        """Drop the unfinished part (its temporary file)."""
        for closing in (self._writer, self._file):
            try:
                if closing is not None:
                    closing.close()
            except Exception:  # noqa: BLE001 - the file is removed anyway
                pass
        self._staged.discard()


def is_parquet(path: Path) -> bool:
    """A complete Parquet file (a dataset, or a part of an earlier version's), not an Arrow
    part nor a streamed one."""
    return Path(path).suffix not in (PART_SUFFIX, salvage.STREAM_SUFFIX)


def read_part(path: Path, columns: Sequence[str] | None = None) -> pa.Table:
    """A part file (or a dataset file) as a table, ``columns`` only if given."""
    if salvage.is_stream(path):
        return salvage.read(path, columns)
    if is_parquet(path):
        return pq.ParquetFile(path).read(columns=list(columns) if columns else None)  # (read_table imports pandas)
    with pa.OSFile(str(path), "rb") as src:  # (read into memory: the table outlives the file)
        table = pa.ipc.open_file(src).read_all()
    return table.select(list(columns)) if columns else table


def schema_of(path: Path) -> pa.Schema:
    if salvage.is_stream(path):
        return salvage.streamed_schema(path)
    if is_parquet(path):
        return pq.read_schema(path)
    with pa.OSFile(str(path), "rb") as src:
        return pa.ipc.open_file(src).schema


def rows_of(path: Path) -> int:
    if salvage.is_stream(path):
        return salvage.streamed_rows(path)
    if is_parquet(path):
        return pq.ParquetFile(path).metadata.num_rows
    with pa.memory_map(str(path), "r") as src:  # (mapped: the batches' bodies are not read)
        f = pa.ipc.open_file(src)
        return sum(f.get_batch(i).num_rows for i in range(f.num_record_batches))


def pieces(path: Path, columns: Sequence[str] | None = None):
    """The file's tables in order, one row group (a Parquet file) or one record batch (a part)
    at a time."""
    if salvage.is_stream(path):
        yield from salvage.pieces(path, columns)
        return
    if is_parquet(path):
        f = pq.ParquetFile(path)
        for g in range(f.metadata.num_row_groups):
            yield f.read_row_group(g, columns=list(columns) if columns else None)
        return
    with pa.OSFile(str(path), "rb") as src:
        f = pa.ipc.open_file(src)
        for i in range(f.num_record_batches):
            t = pa.Table.from_batches([f.get_batch(i)])
            yield t.select(list(columns)) if columns else t
