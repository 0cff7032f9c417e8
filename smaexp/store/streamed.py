"""The dataset streamed into ``signals.parquet`` as a run goes (:class:`StreamedDataset`), and the
thread that keeps its pages on disk (:class:`_Syncer`); used by :class:`smaexp.store.dataset.ParquetSink`."""

from __future__ import annotations

import base64
import os
import threading
from pathlib import Path
from typing import Mapping

import pyarrow as pa
import pyarrow.parquet as pq

from ..fileio import _MODE, fsync_dir
from .salvage import StreamLog, log_path


class RowGroups:
    """Tables gathered into whole row groups of ``size`` rows: :meth:`add` returns the rows
    that complete whole groups (None if none yet), :meth:`rest` the shorter remainder."""

    def __init__(self, size: int):
        self.size = size
        self._pending: list[pa.Table] = []
        self.n_pending = 0

    def add(self, table: pa.Table) -> pa.Table | None:
        self._pending.append(table)
        self.n_pending += table.num_rows
        if self.n_pending < self.size:
            return None
        merged = pa.concat_tables(self._pending)
        whole = (self.n_pending // self.size) * self.size
        rest = merged.slice(whole)
        self._pending, self.n_pending = ([rest] if rest.num_rows else []), rest.num_rows
        return merged.slice(0, whole)

    def rest(self) -> pa.Table | None:
        if not self.n_pending:
            return None
        out = pa.concat_tables(self._pending)
        self._pending, self.n_pending = [], 0
        return out


#: a column is compressed (snappy) where that saves at least this fraction of its bytes, as
#: judged on its first row group; the rest are stored uncompressed. Measured on the PI sine's
#: 12 columns (601 000 rows): snappy on every column 123 ms of the writer thread, none 70 ms,
#: and it saved 3 % of the bytes on 9 of them (noisy floats) but 47-75 % on the other 3
COMPRESS_MIN_SAVING = 0.1
CODEC = "snappy"


def column_codecs(table: pa.Table) -> dict[str, str]:
    """Each column's codec (``CODEC`` or ``"none"``), from trying ``CODEC`` on its first chunk:
    the file is read the same way whichever a column has (Parquet stores it per column chunk)."""
    out = {}
    for name, col in zip(table.column_names, table.columns):
        chunk = col.chunk(0) if col.num_chunks else None
        if chunk is None or len(chunk) == 0 or not pa.types.is_floating(chunk.type):
            out[name] = CODEC  # (flags: a few bytes)
            continue
        width = chunk.type.byte_width
        raw = chunk.buffers()[1].slice(chunk.offset * width, len(chunk) * width)
        packed = pa.compress(raw, codec=CODEC, asbytes=False)
        out[name] = CODEC if packed.size <= (1.0 - COMPRESS_MIN_SAVING) * raw.size else "none"
    return out


def writer_options(table: pa.Table, options: Mapping[str, object] | None) -> dict:
    """``options`` with each column's codec (:func:`column_codecs`) unless they set one."""
    opts = dict(options or {})
    if "compression" not in opts:
        opts["compression"] = column_codecs(table)
    return opts


class StreamedDataset:
    """``signals.parquet`` written as the run goes: rows gathered into row groups of
    ``row_group_rows`` (the last one shorter, as :func:`smaexp.store.dataset.compact` writes
    them) and written to ``.signals.parquet.stream.tmp`` beside it. :meth:`finish` stores the
    schema's metadata (status, trip), fsyncs the file and renames it into place. With ``sync``
    a thread fdatasyncs the file after every row group (:class:`_Syncer`), so that the fsync at
    the end (before the rename: a file that looks complete is complete) has little left to
    wait for (measured: 0.13 s for a 44 MB dataset without it). A file left by a killed run
    has no footer and a hidden name; ``smaexp runs --repair`` removes it and merges the parts.
    The columns' codecs are chosen on the first row group (:func:`column_codecs`)."""

    SUFFIX = ".stream.tmp"

    def __init__(self, run_dir: Path, schema: pa.Schema, *, sync: bool, name: str = "signals.parquet",
                 row_group_rows: int = 65536, write_options: Mapping[str, object] | None = None,
                 path: Path | None = None, log: bool = False):
        self.path = Path(path) if path is not None else Path(run_dir) / f".{name}{self.SUFFIX}"
        #: with ``log``, the row groups are listed beside the file as they are written, so that
        #: a killed process's row groups can be read without the footer (:mod:`smaexp.store.salvage`)
        self._log: StreamLog | None = None
        self._logged = log
        self.row_group_rows = row_group_rows
        self.schema = schema
        self.rows = 0       # written into row groups
        self.received = 0   # given to add()
        self._groups = RowGroups(row_group_rows)
        self._options = write_options
        self._sync = sync
        self._writer: pq.ParquetWriter | None = None  # made with the first row group
        self._fd = -1
        self._syncer: _Syncer | None = None
        #: a write failed (a full disk): nothing more is written, the file is not finished
        self.broken = False

    def _open(self, first: pa.Table) -> pq.ParquetWriter:
        # the Arrow schema (field units, the run's metadata) is stored at the end, with the
        # status only known then (pyarrow restores it from the footer's ARROW:schema key)
        options = writer_options(first, self._options)
        self._writer = pq.ParquetWriter(self.path, self.schema, store_schema=False, **options)
        self._fd = os.open(self.path, os.O_RDONLY)
        self._syncer = _Syncer(self._fd) if self._sync else None
        if self._logged:
            codecs = options["compression"]
            if isinstance(codecs, str):
                codecs = {n: codecs for n in self.schema.names}
            self._log = StreamLog(self.path)
            self._log.header(self.schema, {n: str(c).lower() for n, c in codecs.items()})
        return self._writer

    def add(self, table: pa.Table) -> None:
        self.received += table.num_rows
        whole = self._groups.add(table)
        if whole is not None:
            self._write(whole)

    def _write(self, table: pa.Table) -> None:
        if self.broken:
            raise OSError("the dataset's stream failed earlier in this run")
        try:
            self._write_groups(table)
        except BaseException:
            self.broken = True  # (its writer is left as it is: a footer now could describe it wrongly)
            raise

    def _write_groups(self, table: pa.Table) -> None:
        writer = self._writer or self._open(table)
        if self._log is None:
            writer.write_table(table, row_group_size=self.row_group_rows)
            self.rows += table.num_rows
        else:  # one row group at a time, each listed (and counted) once it is in the file
            for k in range(0, table.num_rows, self.row_group_rows):
                group = table.slice(k, self.row_group_rows)
                writer.write_table(group, row_group_size=self.row_group_rows)
                self._log.group(group.num_rows, os.fstat(self._fd).st_size)
                self.rows += group.num_rows
        if self._syncer is not None:
            self._syncer.poke()

    def flush_pending(self) -> None:
        """The rows gathered towards the next row group written now, as a shorter one (a
        logged stream's record at least once per flush interval, however slow the run)."""
        if self.broken:
            return
        rest = self._groups.rest()
        if rest is not None:
            self._write(rest)

    def abandon(self) -> None:
        """Let the file go as it is (a logged stream: its row groups are the run's record,
        :mod:`smaexp.store.salvage` reads them): no footer, nothing removed."""
        writer, self._writer = self._writer, None
        if writer is not None:  # not closed here (a footer after a failed write could describe it
            writer.is_open = False  # wrongly; pyarrow's own close at its collection swallows errors)
        self._let_go()

    def _let_go(self) -> None:
        """The syncer stopped, the file's descriptor and the log closed (errors ignored)."""
        self._stop_syncer()
        try:
            self._close_fd()
        except OSError:
            pass
        if self._log is not None:
            try:
                self._log.close()
            except OSError:
                pass

    def finish(self, target: Path, metadata: Mapping[str, str]) -> int:
        rest = self._groups.rest()
        if rest is not None:
            self._write(rest)
        if self._writer is None:  # not one row
            self._open(self.schema.empty_table())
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
            self._close_fd()
        os.chmod(self.path, _MODE)
        os.replace(self.path, target)
        fsync_dir(target.parent)
        if self._log is not None:  # (the file is in place: its log says nothing more)
            self._log.close()
            log_path(self.path).unlink(missing_ok=True)
        return self.rows

    def _close_fd(self) -> None:
        fd, self._fd = self._fd, -1  # once only: the number may be another file's afterwards
        if fd >= 0:
            os.close(fd)

    def _stop_syncer(self) -> None:
        syncer, self._syncer = self._syncer, None
        if syncer is not None:
            syncer.stop()

    def discard(self) -> None:
        try:
            if self._writer is not None:
                self._writer.close()
        except Exception:  # noqa: BLE001 - it is being thrown away
            pass
        self._let_go()
        for path in (self.path, log_path(self.path)):
            path.unlink(missing_ok=True)


class GuardedStream:
    """A :class:`StreamedDataset` beside the parts that hold the same rows (the dataset's, the
    weights'): fed by a writer thread, dropped from the loop's thread when a run ends without a
    close, taken once by the close. Its first error drops it for good (the parts hold every
    row: the close merges them instead). ``make(table)`` makes it from the first table if it
    was not given made (``stream``)."""

    def __init__(self, make=None, stream: StreamedDataset | None = None, strict: bool = False):
        self._make = make
        self.stream = stream
        self.failed = False
        #: the stream is the only record (no parts beside it): its errors are the caller's
        self.strict = strict
        self._lock = threading.Lock()

    def add(self, table: pa.Table) -> None:
        with self._lock:
            if self.failed:
                return
            try:
                if self.stream is None:
                    if self._make is None:
                        return
                    self.stream = self._make(table)
                self.stream.add(table)
            except Exception:  # noqa: BLE001 - the parts hold every row: the close merges them
                if self.strict:
                    raise
                self._drop()

    def flush_pending(self) -> None:
        """The stream's gathered rows into a row group now (see :meth:`StreamedDataset.flush_pending`)."""
        with self._lock:
            if self.stream is not None and not self.failed:
                self.stream.flush_pending()

    def _drop(self) -> None:
        stream, self.stream, self.failed = self.stream, None, True
        if stream is not None:
            stream.discard()

    def discard(self) -> None:
        """Drop the streamed file (the run ends without a close: its parts are the record)."""
        with self._lock:
            self._drop()

    def take(self) -> StreamedDataset | None:
        """The stream, for the close to finish or discard (None: it failed or never began)."""
        with self._lock:
            stream, self.stream, self.failed = self.stream, None, True
        return stream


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
