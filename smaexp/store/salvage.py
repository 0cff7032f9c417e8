"""Reading a streamed Parquet file that has no footer yet: the record of a simulated run.

A simulated or replayed run writes its rows once, into the dataset streamed as the run goes
(``signals.parts/part-00000.stream``, see :class:`smaexp.store.dataset.ParquetSink`), instead
of twice (the stream and Arrow parts: the parts were a third of a 601 s PI run's end-to-end
time). A Parquet file is readable only once its footer is written, so the stream keeps a log
beside it (``part-00000.stream.log``, JSON lines): a header with the Arrow schema and each
column's codec, then one line per row group, written once the row group is in the file (its
rows, the file's length after it and the wall-clock time). A process killed mid-run leaves the file's complete row
groups and the log; this module reads those row groups back without the footer, by walking
the pages each column chunk holds (a page header, Thrift's compact protocol, then the page).

What it reads is what :class:`smaexp.store.streamed.StreamedDataset` writes: required (not
nullable) float64 and boolean columns, PLAIN-encoded data pages (v1 or v2), no dictionary,
uncompressed or compressed with a codec ``pyarrow.decompress`` knows. Anything else, or a row
group whose pages do not end where the log says, ends the reading there: the rows before it
are the record (a row group the log lists but the file lost, as a power cut may leave it,
is not guessed at).
"""

from __future__ import annotations

import base64
import json
import mmap
import os
import struct
import time
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np
import pyarrow as pa

#: a streamed part's suffix (its log: the same name and ``LOG_SUFFIX``)
STREAM_SUFFIX = ".stream"
LOG_SUFFIX = ".log"
FORMAT = "smaexp-stream-1"
_MAGIC = b"PAR1"
# Parquet page types and the PLAIN encoding (parquet.thrift)
_DATA_PAGE, _DATA_PAGE_V2, _PLAIN = 0, 3, 0
_MAX_DEPTH = 8


def log_path(path: Path) -> Path:
    return Path(path).with_name(Path(path).name + LOG_SUFFIX)


def is_stream(path: Path) -> bool:
    return Path(path).suffix == STREAM_SUFFIX


class StreamLog:
    """The writer's side of the log: :meth:`header` once the file's first bytes are written,
    :meth:`group` after each row group (each line handed to the OS at once, not fsynced: the
    rows of a run that writes its record only here are made again from its spec)."""

    def __init__(self, path: Path):
        self.path = log_path(path)
        self._f = open(self.path, "w", encoding="utf-8")

    def _line(self, record: dict) -> None:
        self._f.write(json.dumps(record) + "\n")
        self._f.flush()

    def header(self, schema: pa.Schema, codecs: dict[str, str]) -> None:
        self._line({"format": FORMAT, "schema": base64.b64encode(schema.serialize().to_pybytes()).decode(),
                    "codecs": codecs})

    def group(self, rows: int, end: int) -> None:
        self._line({"rows": int(rows), "end": int(end), "unix": round(time.time(), 6)})

    def close(self) -> None:
        self._f.close()


def _read_log(path: Path) -> tuple[pa.Schema, dict[str, str], list[tuple[int, int]]]:
    """(schema, codecs, [(rows, end)]) from a stream's log; a torn last line is left out."""
    lines = log_path(path).read_text(encoding="utf-8").splitlines()
    if not lines:
        raise ValueError("the stream's log is empty")
    head = json.loads(lines[0])
    if head.get("format") != FORMAT:
        raise ValueError(f"the stream's log is not {FORMAT}")
    schema = pa.ipc.read_schema(pa.py_buffer(base64.b64decode(head["schema"])))
    groups = []
    for line in lines[1:]:
        try:
            rec = json.loads(line)
            groups.append((int(rec["rows"]), int(rec["end"])))
        except (ValueError, KeyError, TypeError):
            break  # (a line cut short by the kill)
    return schema, dict(head["codecs"]), groups


def has_record(path: Path) -> bool:
    """Whether the stream's log has its header (a process killed before it, or while writing
    it, left no row of the stream readable: nothing to read, nothing to merge)."""
    try:
        _read_log(path)
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return True


def streamed_schema(path: Path) -> pa.Schema:
    return _read_log(path)[0]


def streamed_rows(path: Path) -> int:
    """The rows of the stream's complete row groups: those :func:`pieces` gives (every page
    read, so that the count is what a reader gets; a stream is counted only at a close cut
    short or a repair)."""
    names = streamed_schema(path).names if has_record(path) else []
    return sum(t.num_rows for t in pieces(path, names[:1])) if names else 0


class _Unreadable(Exception):
    """The stream cannot be read past this point."""


class _Reader:
    """Thrift compact protocol, what a page header needs (structs, integers, binaries, lists)."""

    def __init__(self, buf, pos: int, stop: int):
        self.b, self.p, self.stop = buf, pos, stop
        self.depth = 0

    def _byte(self) -> int:
        if self.p >= self.stop:
            raise _Unreadable("page header past the row group")
        v = self.b[self.p]
        self.p += 1
        return v

    def _varint(self) -> int:
        shift = v = 0
        while True:
            x = self._byte()
            v |= (x & 0x7F) << shift
            shift += 7
            if not x & 0x80:
                return v
            if shift > 63:
                raise _Unreadable("varint too long")

    def _zigzag(self) -> int:
        v = self._varint()
        return (v >> 1) ^ -(v & 1)

    def _value(self, t: int):
        if t in (1, 2):  # a boolean field: its value is its type
            return t == 1
        if t == 3:
            return self._byte()
        if t in (4, 5, 6):
            return self._zigzag()
        if t == 7:
            self.p += 8
            if self.p > self.stop:
                raise _Unreadable("double past the row group")
            return struct.unpack_from("<d", self.b, self.p - 8)[0]
        if t == 8:
            n = self._varint()
            self.p += n
            if self.p > self.stop:
                raise _Unreadable("binary past the row group")
            return None  # (statistics: not needed)
        if t in (9, 10):
            h = self._byte()
            n, et = h >> 4, h & 0x0F
            if n == 15:
                n = self._varint()
            return [self._byte() == 1 if et in (1, 2) else self._value(et) for _ in range(n)]
        if t == 12:
            return self.struct()
        raise _Unreadable(f"thrift type {t}")

    def struct(self) -> dict[int, object]:
        self.depth += 1
        if self.depth > _MAX_DEPTH:  # (a page header nests three deep: damaged bytes)
            raise _Unreadable("structs nested too deep")
        try:
            return self._fields()
        finally:
            self.depth -= 1

    def _fields(self) -> dict[int, object]:
        out: dict[int, object] = {}
        fid = 0
        while True:
            h = self._byte()
            if h == 0:
                return out
            t, delta = h & 0x0F, h >> 4
            fid = fid + delta if delta else self._zigzag()
            out[fid] = self._value(t)


def _column_chunk(r: _Reader, rows: int, codec: str, is_bool: bool) -> np.ndarray:
    """A column chunk's values: its pages from ``r``'s position until ``rows`` values."""
    parts: list[np.ndarray] = []
    have = 0
    while have < rows:
        h = r.struct()
        kind, raw_size, size = h.get(1), h.get(2), h.get(3)
        if not isinstance(size, int) or not isinstance(raw_size, int) or size < 0 or raw_size < 0:
            raise _Unreadable("page header without its sizes")
        start, r.p = r.p, r.p + size
        if r.p > r.stop:
            raise _Unreadable("page past the row group")
        page = r.b[start:r.p]
        if kind == _DATA_PAGE:
            d = h.get(5) or {}
            n, enc, levels, compressed = d.get(1), d.get(2), 0, True
        elif kind == _DATA_PAGE_V2:
            d = h.get(8) or {}
            n, enc = d.get(1), d.get(4)
            levels, compressed = int(d.get(5) or 0) + int(d.get(6) or 0), d.get(7, True)
        else:
            raise _Unreadable(f"page type {kind}")
        if enc != _PLAIN or not isinstance(n, int) or n <= 0 or have + n > rows:
            raise _Unreadable("not a PLAIN page of this row group")
        have += n
        body = page[levels:]
        if compressed and codec not in ("none", "uncompressed"):
            body = pa.decompress(body, decompressed_size=raw_size - levels, codec=codec, asbytes=True)
        if is_bool:
            bits = np.frombuffer(body, dtype=np.uint8)
            if bits.size * 8 < n:
                raise _Unreadable("boolean page too short")
            parts.append(np.unpackbits(bits, bitorder="little")[:n].astype(bool))
        else:
            if len(body) < 8 * n:
                raise _Unreadable("float page too short")
            parts.append(np.frombuffer(body, dtype="<f8", count=n).copy())
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def _array(values: np.ndarray, is_bool: bool) -> pa.Array:
    if is_bool:
        bits = np.packbits(values, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), len(values), [None, pa.py_buffer(bits)])
    return pa.Array.from_buffers(pa.float64(), len(values), [None, pa.py_buffer(values)])


def pieces(path: Path, columns: Sequence[str] | None = None) -> Iterator[pa.Table]:
    """The stream's complete row groups as tables, in order (``columns`` only, if given), as
    far as they can be read (module docstring)."""
    path = Path(path)
    if not log_path(path).exists():
        return
    schema, codecs, groups = _read_log(path)
    for f in schema:
        if f.nullable or f.type not in (pa.float64(), pa.bool_()):
            raise ValueError(f"a streamed part holds required float64 and boolean columns, not {f}")
    keep = list(columns) if columns else schema.names
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size < len(_MAGIC) or not groups:
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            if buf[:4] != _MAGIC:
                return
            pos = len(_MAGIC)
            for rows, end in groups:
                if end > size or end <= pos:
                    return
                r = _Reader(buf, pos, end)
                cols = {}
                try:
                    for f in schema:
                        is_bool = f.type == pa.bool_()
                        values = _column_chunk(r, rows, codecs.get(f.name, "none"), is_bool)
                        if f.name in keep:
                            cols[f.name] = _array(values, is_bool)
                except (_Unreadable, pa.ArrowException, ValueError):  # (a damaged page: a codec's error)
                    return
                if r.p != end:
                    return  # (pages and log disagree: not this writer's row group)
                pos = end
                fields = [schema.field(n) for n in keep]
                yield pa.Table.from_arrays([cols[n] for n in keep], schema=pa.schema(fields, metadata=schema.metadata))


def read(path: Path, columns: Sequence[str] | None = None) -> pa.Table:
    """Every complete row group of the stream, as one table."""
    tables = list(pieces(path, columns))
    if tables:
        return pa.concat_tables(tables)
    schema = streamed_schema(path)
    if columns:
        schema = pa.schema([schema.field(n) for n in columns], metadata=schema.metadata)
    return schema.empty_table()
