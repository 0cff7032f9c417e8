"""A simulated run's record is its streamed dataset (smaexp.store.salvage): the complete row
groups of a stream without its footer read back bit for bit, whatever the kill left.

Oracle: pyarrow's own reading of the same stream once finished (its footer written), and the
tables that went in."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smaexp.protocols import Channel
from smaexp.store import dataset, parts, salvage
from smaexp.store.streamed import StreamedDataset

CHANNELS = [Channel("t", "s", "time", "time"), Channel("x", "mm", "measurement", "noisy"),
            Channel("steps", "mm", "reference", "steps: snappy packs it"),
            Channel("flag", "", "flag", "a flag", dtype="bool")]
SCHEMA = dataset.arrow_schema(CHANNELS, {"smaexp.run_id": "run-x"})
SPECIAL = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, 1.7976931348623157e308])


def _tables(rng: np.random.Generator, sizes: list[int]) -> list[pa.Table]:
    out, k = [], 0
    for m in sizes:
        x = rng.normal(size=m)
        x[: min(m, SPECIAL.size)] = SPECIAL[: min(m, SPECIAL.size)]
        cols = [np.arange(k, k + m) * 1e-3, x, np.floor(np.arange(k, k + m) / 700.0), rng.random(m) > 0.5]
        out.append(pa.Table.from_arrays([dataset.bool_array(c) if i == 3 else dataset.f64_array(c)
                                         for i, c in enumerate(cols)], schema=SCHEMA))
        k += m
    return out


def _same(a: pa.Table, b: pa.Table) -> bool:
    """The same columns and the same bits in each (``Table.equals`` calls NaN unequal)."""
    if a.schema.names != b.schema.names or a.num_rows != b.num_rows:
        return False
    for name in a.schema.names:
        x, y = a[name].to_numpy(), b[name].to_numpy()
        if x.dtype != y.dtype or not np.array_equal(x.view(np.uint64) if x.dtype == np.float64 else x,
                                                    y.view(np.uint64) if y.dtype == np.float64 else y):
            return False
    return True


def _stream(folder: Path, tables: list[pa.Table], group_rows: int, codecs=None) -> StreamedDataset:
    options = dict(dataset.WRITE_OPTIONS, **({"compression": codecs} if codecs else {}))
    s = StreamedDataset(folder, SCHEMA, sync=False, path=folder / "part-00000.stream", log=True,
                        row_group_rows=group_rows, write_options=options)
    for t in tables:
        s.add(t)
    return s


def _groups_in(log: Path, size: int) -> int:
    n = 0
    for line in log.read_text().splitlines()[1:]:
        rec = json.loads(line)
        if rec["end"] > size:
            break
        n += rec["rows"]
    return n


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(sizes=st.lists(st.integers(1, 2000), min_size=1, max_size=6), group_rows=st.sampled_from([3, 500, 1024, 4096]),
       codecs=st.sampled_from([None, "none", "snappy"]), seed=st.integers(0, 2**31 - 1), cut=st.floats(0.0, 1.0))
def test_the_complete_row_groups_of_a_cut_stream_are_read_back_bit_for_bit(tmp_path, sizes, group_rows, codecs,
                                                                            seed, cut):
    import tempfile
    folder = Path(tempfile.mkdtemp(dir=tmp_path))  # (one folder per example)
    tables = _tables(np.random.default_rng(seed), sizes)
    s = _stream(folder, tables, group_rows, codecs)
    path = folder / "part-00000.stream"
    whole = pa.concat_tables(tables)
    in_groups = s.rows
    assert in_groups == (whole.num_rows // group_rows) * group_rows
    # the file as a kill leaves it, cut anywhere: exactly the row groups before the cut
    size = path.stat().st_size if path.exists() else 0
    cut_at = int(cut * size)
    copy = folder / "cut" / "part-00000.stream"
    copy.parent.mkdir()
    if path.exists():
        copy.write_bytes(path.read_bytes()[:cut_at])
        shutil.copy(salvage.log_path(path), salvage.log_path(copy))
        expect = _groups_in(salvage.log_path(path), cut_at)
    else:  # (fewer rows than a row group: nothing written yet)
        expect = 0
    assert salvage.streamed_rows(copy) == parts.rows_of(copy) == expect
    got = pa.concat_tables(list(salvage.pieces(copy))) if expect else None
    if expect:
        assert _same(got, whole.slice(0, expect))  # bits, NaN and -0 included
        assert got.schema.equals(SCHEMA, check_metadata=True)
    # the stream finished: pyarrow reads the same rows, and the salvage of it the same again
    s.finish(folder / "done.parquet", {"smaexp.status": "completed"})
    done = pq.read_table(folder / "done.parquet")
    assert _same(done, whole)
    assert not salvage.log_path(path).exists() and not path.exists()


def test_a_torn_log_line_and_a_log_past_the_file_end_the_record_there(tmp_path):
    tables = _tables(np.random.default_rng(1), [2500, 2500])
    s = _stream(tmp_path, tables, 1000)
    path, log = tmp_path / "part-00000.stream", salvage.log_path(tmp_path / "part-00000.stream")
    assert s.rows == 5000 and salvage.streamed_rows(path) == 5000
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][:7])  # the last line cut mid-write
    assert salvage.streamed_rows(path) == 4000
    log.write_text("\n".join(lines) + "\n" + json.dumps({"rows": 1000, "end": 10**9, "unix": 0}) + "\n")
    assert salvage.streamed_rows(path) == 5000  # a row group the file does not hold: not guessed at


def test_a_damaged_page_header_ends_the_record_before_its_row_group(tmp_path):
    tables = _tables(np.random.default_rng(2), [3000])
    _stream(tmp_path, tables, 1000, "none")
    path = tmp_path / "part-00000.stream"
    ends = [json.loads(line)["end"] for line in salvage.log_path(path).read_text().splitlines()[1:]]
    raw = bytearray(path.read_bytes())
    raw[ends[0]] = 0x0B  # the second row group's first page header: a thrift map, not a page
    path.write_bytes(bytes(raw))
    got = salvage.read(path)
    assert _same(got, pa.concat_tables(tables).slice(0, 1000))


def test_a_stream_only_sink_writes_no_part_and_its_record_survives_an_abandoned_close(tmp_path, monkeypatch):
    def no_parts(*a, **k):
        raise AssertionError("a stream-only sink wrote an Arrow part")

    monkeypatch.setattr(parts.PartWriter, "__init__", no_parts)
    with pytest.raises(ValueError, match="durable"):
        dataset.ParquetSink(tmp_path, stream_only=True)
    sink = dataset.ParquetSink(tmp_path, durable=False, stream_only=True, flush_interval_s=1e9)
    sink.open("run-x", CHANNELS, {})
    k = 0
    for m in (30000, 40000, 5000):
        steps = np.arange(k, k + m)
        sink.write({"t": steps * 1e-3, "x": np.sin(steps), "steps": steps // 7, "flag": (steps % 3 == 0) * 1.0})
        k += m
    assert sink.rows_written == dataset.ROW_GROUP_ROWS  # the one complete row group
    sink.flush()   # (a flush interval passing): the rest as a shorter row group
    assert sink.rows_written == 75000
    sink.discard_stream()  # a close cut short: the stream stays as the record
    record = sorted(p.name for p in (tmp_path / dataset.PARTS).iterdir())
    assert record == ["part-00000.stream", "part-00000.stream.log"]
    assert dataset.signals_rows(tmp_path) == 75000
    t = np.concatenate([b["t"] for b in dataset.iter_signals(tmp_path, ["t"])])
    assert np.array_equal(t, np.arange(75000) * 1e-3)
    assert dataset.compact(tmp_path, {"smaexp.status": "aborted"}) == 75000  # the repair's merge
    f = pq.ParquetFile(tmp_path / dataset.SIGNALS)
    assert f.metadata.num_rows == 75000 and f.schema_arrow.metadata[b"smaexp.status"] == b"aborted"
    assert not (tmp_path / dataset.PARTS).exists()


def test_a_stream_only_sinks_close_renames_the_stream_into_place(tmp_path):
    sink = dataset.ParquetSink(tmp_path, durable=False, stream_only=True)
    sink.open("run-x", CHANNELS, {})
    steps = np.arange(100_000)
    sink.write({"t": steps * 1e-3, "x": np.cos(steps), "steps": steps // 7, "flag": (steps % 2) * 1.0})
    assert sink.close("completed") == 100_000
    sink.wait()
    assert sorted(p.name for p in tmp_path.iterdir()) == [dataset.SIGNALS]
    table = pq.read_table(tmp_path / dataset.SIGNALS)
    assert table.num_rows == 100_000 and table.schema.metadata[b"smaexp.status"] == b"completed"
    assert [table.schema.field(n).metadata[b"unit"] for n in ("t", "x")] == [b"s", b"mm"]
    assert table["flag"].to_pylist()[:4] == [False, True, False, True]


@pytest.mark.parametrize("log", [None, "", '{"format": "smaexp-str'])
def test_a_stream_killed_before_its_logs_header_is_no_part(tmp_path, log):
    """Killed between the file's first bytes and its log's header (or inside the header): no
    row of it is readable, so it is no part: the run reads as having none, the merge skips it."""
    parts_dir = tmp_path / dataset.PARTS
    parts_dir.mkdir()
    (parts_dir / "part-00000.stream").write_bytes(b"PAR1" + b"\0" * 100)
    if log is not None:
        (parts_dir / "part-00000.stream.log").write_text(log)
    assert parts.part_files(parts_dir) == []
    assert dataset.signals_rows(tmp_path) == 0 and not dataset.has_dataset(tmp_path)
    assert dataset.compact(tmp_path) is None and not parts_dir.exists()


@pytest.mark.parametrize("damage", ["page body", "nested structs"])
def test_a_damaged_row_group_ends_the_record_before_it_without_an_error(tmp_path, damage):
    """A compressed page whose bytes the codec cannot read, or bytes that nest structs without
    end where a page header should be: the row groups before it are the record."""
    tables = _tables(np.random.default_rng(4), [3000])
    _stream(tmp_path, tables, 1000, "snappy")
    path = tmp_path / "part-00000.stream"
    ends = [json.loads(line)["end"] for line in salvage.log_path(path).read_text().splitlines()[1:]]
    raw = bytearray(path.read_bytes())
    if damage == "page body":  # the second row group's first page's body, past its header
        raw[ends[0] + 40:ends[0] + 200] = b"\xff" * 160
    else:
        raw[ends[0]:ends[1]] = b"\x1c" * (ends[1] - ends[0])
    path.write_bytes(bytes(raw))
    got = salvage.read(path)
    assert _same(got, pa.concat_tables(tables).slice(0, 1000))
    assert salvage.streamed_rows(path) == 1000  # the count is what a reader gets
