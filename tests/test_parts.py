"""The part files of a dataset (smaexp.store.parts): Arrow IPC files now, Parquet files from earlier
versions; both are read, merged and repaired the same way, and a damaged part is named."""

from __future__ import annotations

import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from smaexp.errors import DataFileError
from smaexp.store import catalog as store
from smaexp.store import dataset, parts
from smaexp.sweep.metrics import error_stats_after
from tests.test_memory import _sink_with_parts


def _as_parquet_parts(run_dir):
    """The same parts as an earlier version wrote them: uncompressed Parquet files."""
    for p in parts.part_files(run_dir / store.PARTS):
        table = parts.read_part(p)
        pq.write_table(table, p.with_suffix(".parquet"), compression="none", use_dictionary=False)
        p.unlink()


def _everything_read(run_dir):
    return {"table": store.read_signals_table(run_dir), "rows": store.signals_rows(run_dir),
            "schema": store.signals_schema(run_dir), "last_t": dataset.last_value(run_dir, "t"),
            "t": np.concatenate([b["t"] for b in store.iter_signals(run_dir, ["t"])]),
            "stats": error_stats_after(run_dir, "displacement", 0.01)}


def test_parts_are_arrow_ipc_files_with_the_schema_and_its_units(tmp_path):
    _sink_with_parts(tmp_path, 20_000, part_rows=7000)
    files = parts.part_files(tmp_path / store.PARTS)
    assert [p.name for p in files] == ["part-00000.arrow", "part-00001.arrow", "part-00002.arrow"]
    with pa.OSFile(str(files[0]), "rb") as src:
        table = pa.ipc.open_file(src).read_all()
    assert table.schema.metadata[b"smaexp.run_id"] == b"run-x"
    assert table.schema.field("displacement").metadata[b"unit"] == b"mm"


def test_arrow_and_parquet_parts_read_and_merge_alike(tmp_path):
    a, b = tmp_path / "arrow", tmp_path / "parquet"
    for d in (a, b):
        d.mkdir()
        _sink_with_parts(d, 30_000, part_rows=7000)
    _as_parquet_parts(b)
    assert {p.suffix for p in parts.part_files(b / store.PARTS)} == {".parquet"}
    got_a, got_b = _everything_read(a), _everything_read(b)
    assert got_a["table"].equals(got_b["table"]) and got_a["table"].num_rows == 30_000
    assert got_a["schema"].equals(got_b["schema"], check_metadata=True)
    assert got_a["rows"] == got_b["rows"] == 30_000 and got_a["last_t"] == got_b["last_t"] == 29_999 * 1e-3
    assert np.array_equal(got_a["t"], got_b["t"])
    assert got_a["stats"]["rms_error"] == pytest.approx(got_b["stats"]["rms_error"], rel=1e-12)
    assert store.compact(a) == store.compact(b) == 30_000
    assert pq.read_table(a / store.SIGNALS).equals(pq.read_table(b / store.SIGNALS))


def test_a_truncated_part_is_named_in_one_error(tmp_path):
    _sink_with_parts(tmp_path, 20_000, part_rows=7000)
    last = parts.part_files(tmp_path / store.PARTS)[-1]
    last.write_bytes(last.read_bytes()[:1000])  # what a crash of the machine may leave
    for read in (store.read_signals_table, store.signals_rows, lambda d: list(store.iter_signals(d))):
        with pytest.raises(DataFileError, match="corrupt or truncated"):
            read(tmp_path)
    shutil.rmtree(tmp_path / store.PARTS)
    assert not dataset.has_dataset(tmp_path) and error_stats_after(tmp_path, "displacement", 0.0) == {}


def test_columns_are_compressed_where_it_pays_in_the_stream_and_in_the_merge(tmp_path):
    # _sink_with_parts: reference, displacement and voltage are normal noise (snappy saves
    # nothing), temperature is constant and t regular (snappy saves most)
    a, b = tmp_path / "streamed", tmp_path / "merged"
    for d, stream in ((a, True), (b, False)):
        d.mkdir()
        _sink_with_parts(d, 100_000, part_rows=7000, stream=stream).close("completed")
    for d in (a, b):
        md = pq.ParquetFile(d / store.SIGNALS).metadata
        codecs = {md.row_group(0).column(i).path_in_schema: md.row_group(0).column(i).compression
                  for i in range(md.num_columns)}
        assert codecs == {"t": "SNAPPY", "reference": "UNCOMPRESSED", "displacement": "UNCOMPRESSED",
                          "temperature": "SNAPPY", "voltage": "UNCOMPRESSED"}, d.name
        assert all(md.row_group(g).column(0).compression == "SNAPPY" for g in range(md.num_row_groups))
    assert pq.read_table(a / store.SIGNALS).equals(pq.read_table(b / store.SIGNALS))


def test_the_codec_choice_is_on_the_first_chunk_of_each_float_column():
    from smaexp.store.streamed import column_codecs

    rng = np.random.default_rng(3)
    noise, smooth = rng.normal(size=5000), np.repeat(np.arange(50.0), 100)
    table = pa.table({"noise": noise, "smooth": smooth, "flag": pa.array(noise > 0)})
    assert column_codecs(table) == {"noise": "none", "smooth": "snappy", "flag": "snappy"}
    sliced = pa.table({"x": pa.chunked_array([pa.array(np.concatenate([smooth, noise])).slice(5000)])})
    assert column_codecs(sliced) == {"x": "none"}  # the slice's own values, not its parent buffer's
    assert column_codecs(pa.table({"e": pa.array([], pa.float64())})) == {"e": "snappy"}


def test_a_part_written_block_by_block_is_the_part_of_the_blocks_concatenated(tmp_path):
    # store.parts.PartWriter (the sink's): byte for byte what write_part makes of the whole
    tables = [pa.table({"t": np.arange(k, k + n) * 1e-3, "x": np.full(n, 0.5 * k)})
              for k, n in ((0, 5), (5, 7), (12, 3))]
    parts.write_part(tmp_path / "whole.arrow", pa.concat_tables(tables), sync=False)
    w = parts.PartWriter(tmp_path / "blocks.arrow", tables[0].schema, sync=False)
    for t in tables:
        w.write(t)
    assert w.close() == 15
    assert (tmp_path / "blocks.arrow").read_bytes() == (tmp_path / "whole.arrow").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocks.arrow", "whole.arrow"]  # no temporary file
