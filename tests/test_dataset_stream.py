"""The dataset written as the run goes (issue 12.2's close): the streamed ``signals.parquet`` is the
merge of the parts byte for byte in content, a failure keeps every row, a killed run's streamed
file is removed by the repair, the metrics from the sink's copies are the file's, and parts are
fsynced only where the rows cannot be made again."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from smaexp.protocols import Channel
from smaexp.run.repair import repair
from smaexp.store import dataset, catalog as store, streamed
from smaexp.run.scoring import tracking_metrics
from smaexp.run.session import execute
from smaexp.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
THESIS = ROOT / "experiments" / "thesis"
CHANNELS = [Channel("t", "s", "time", "time"), Channel("reference", "mm", "reference", "r"),
            Channel("displacement", "mm", "measurement", "d"), Channel("voltage", "V", "command", "v")]
STREAM_TMP = f".{store.SIGNALS}{streamed.StreamedDataset.SUFFIX}"


def _fill(run_dir: Path, n_rows: int, *, stream: bool = True, **kw) -> dataset.ParquetSink:
    """A sink given ``n_rows`` in blocks of random sizes (parts of 7000 rows)."""
    sink = dataset.ParquetSink(run_dir, part_rows=7000, flush_interval_s=1e9, **kw)
    sink.open("run-s", CHANNELS, {})
    if not stream:
        sink.discard_stream()
    rng = np.random.default_rng(3)
    k = 0
    while k < n_rows:
        m = min(int(rng.integers(1, 5000)), n_rows - k)
        steps = np.arange(k, k + m)
        sink.write({"t": steps * 1e-3, "reference": rng.normal(size=m), "displacement": rng.normal(size=m),
                    "voltage": rng.normal(size=m), "step": steps})
        k += m
    return sink


def test_the_streamed_dataset_is_the_merge_of_the_parts(tmp_path):
    a, b = tmp_path / "streamed", tmp_path / "merged"
    a.mkdir(), b.mkdir()
    sa, sb = _fill(a, 150_000), _fill(b, 150_000, stream=False)
    for s in (sa, sb):
        s.extra_metadata["smaexp.trip"] = json.dumps({"channel": "temperature"})
        assert s.close("aborted") == 150_000
    fa, fb = pq.ParquetFile(a / store.SIGNALS), pq.ParquetFile(b / store.SIGNALS)
    groups = [[f.metadata.row_group(i).num_rows for i in range(f.metadata.num_row_groups)] for f in (fa, fb)]
    assert groups[0] == groups[1] == [65536, 65536, 18928]
    ta, tb = fa.read(), fb.read()
    assert ta.equals(tb, check_metadata=True)  # values, schema metadata (status, trip, run id)
    assert ta.schema.metadata[b"smaexp.status"] == b"aborted"
    assert pq.read_table(a / store.SIGNALS).schema.equals(tb.schema, check_metadata=True)
    for f in CHANNELS:
        assert ta.schema.field(f.name).metadata[b"unit"] == f.unit.encode()
    assert dict(fa.metadata.metadata) == dict(fb.metadata.metadata)  # the footer's key/value pairs
    for d in (a, b):
        assert sorted(p.name for p in d.iterdir()) == [store.SIGNALS]  # no parts, no temporary file
    assert oct(os.stat(a / store.SIGNALS).st_mode & 0o777) == oct(os.stat(b / store.SIGNALS).st_mode & 0o777)


def test_a_failing_stream_keeps_every_row_in_the_parts(tmp_path, monkeypatch):
    sink = _fill(tmp_path, 30_000)
    buffered = sink._buffered
    assert buffered  # rows not yet in a part when the close begins

    def full(self, target, metadata):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(streamed.StreamedDataset, "finish", full)
    with pytest.raises(OSError):
        sink.close("completed")
    assert not (tmp_path / store.SIGNALS).exists() and not (tmp_path / STREAM_TMP).exists()
    assert store.signals_rows(tmp_path) == 30_000  # the parts hold every row
    monkeypatch.undo()
    assert store.compact(tmp_path) == 30_000


def test_a_stream_missing_rows_is_not_used(tmp_path):
    """Rows that reached the parts but not the stream (another writer of the parts): the close
    merges the parts instead of renaming a dataset that lacks them."""
    sink = _fill(tmp_path, 20_000)
    sink._stream.stream.received -= 1
    assert sink.close("completed") == 20_000
    assert store.signals_rows(tmp_path) == 20_000 and not (tmp_path / STREAM_TMP).exists()


def test_repair_removes_the_streamed_file_of_a_killed_run(tmp_path):
    out = execute(load_spec(THESIS / "sine_pi.yaml", ["duration=0.3"]), tmp_path / "data")
    run_dir = out.run_dir
    want = store.read_signals_table(run_dir)
    # what a SIGKILL leaves now: the parts, and a streamed file without its footer
    (run_dir / store.PARTS).mkdir()
    (run_dir / store.SIGNALS).rename(run_dir / store.PARTS / "part-00000.parquet")
    (run_dir / STREAM_TMP).write_bytes(b"PAR1 half a row group")
    assert store.signals_rows(run_dir) == want.num_rows  # readers ignore it
    meta = store.read_meta(run_dir)
    meta.update(status="running", process={"pid": 2 ** 22 + 1, "host": meta["process"]["host"]})
    store.write_meta(run_dir, meta)
    assert repair(run_dir)["n_samples"] == want.num_rows
    assert sorted(p.name for p in run_dir.iterdir()) == ["meta.json", store.SIGNALS, "spec.yaml"]
    assert store.read_signals_table(run_dir).equals(want)


@pytest.mark.parametrize("spec,executor", [("sine_pi.yaml", "compiled"), ("sine_pi.yaml", "python"),
                                           ("sine_kp.yaml", "compiled")])
def test_metrics_from_the_sinks_copies_are_the_files(tmp_path, spec, executor):
    out = execute(load_spec(THESIS / spec, ["duration=12", f"outputs.executor={executor}"]), tmp_path)
    assert out.meta["executor"] == executor and out.meta["status"] == "completed"
    unit = out.meta["columns"]["reference"]["unit"]
    from_file = tracking_metrics(out.run_dir, out.meta, unit, adapting=out.meta["controller"] == "inverse_kp")
    assert json.dumps(from_file, sort_keys=True) == json.dumps(out.meta["metrics"], sort_keys=True)
    assert np.isfinite(out.meta["metrics"]["rms_error"])


def test_kept_columns_stop_at_their_budget(tmp_path):
    small = _fill(tmp_path, 10_000, keep=["t", "displacement"], keep_bytes=8 * 2 * 9_000)
    assert small.kept is None  # outgrew it: the metrics read the file
    (tmp_path / "b").mkdir()
    big = _fill(tmp_path / "b", 10_000, keep=["t", "displacement", "absent"])
    kept = big.kept
    assert sorted(kept) == ["displacement", "t"] and kept["t"].size == 10_000
    big.close("completed")
    assert np.array_equal(kept["displacement"], pq.read_table(tmp_path / "b" / store.SIGNALS)
                          .column("displacement").to_numpy())


def test_kept_columns_are_copies_read_as_views_up_to_the_exact_budget():
    from smaexp.store.kept import KeptColumns
    rng = np.random.default_rng(3)
    kept = KeptColumns(["t", "y"], max_bytes=8 * 2 * 100)  # two columns, 100 rows
    assert {k: v.size for k, v in kept.columns().items()} == {"t": 0, "y": 0}  # none added yet
    blocks = [rng.normal(size=(2, n)) for n in (1, 37, 0, 50, 12)]  # 100 rows in all
    for b in blocks:
        src = {"t": b[0].copy(), "y": b[1].copy()}
        kept.add(src)
        src["t"][:] = np.nan  # the block's buffer used again: the kept rows are copies
    cols = kept.columns()
    assert np.array_equal(cols["t"], np.concatenate([b[0] for b in blocks]))
    assert np.array_equal(cols["y"], np.concatenate([b[1] for b in blocks]))
    assert np.shares_memory(cols["t"], kept.columns()["t"])  # read at the close: a view, no join
    kept.add({"t": np.zeros(1), "y": np.zeros(1)})  # row 101: over the budget, dropped for good
    assert kept.dropped and kept.columns() is None
    kept.add({"t": np.zeros(1), "y": np.zeros(1)})
    assert kept.columns() is None


@pytest.mark.parametrize("durable", [True, False])
def test_parts_are_fsynced_only_when_durable(tmp_path, monkeypatch, durable):
    synced: list[str] = []
    real = os.fsync

    def fsync(fd):
        synced.append(os.readlink(f"/proc/self/fd/{fd}") if os.path.exists(f"/proc/self/fd/{fd}") else "?")
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    sink = _fill(tmp_path, 30_000, durable=durable)
    sink.flush()
    part_syncs = [p for p in synced if store.PARTS in p or p.endswith(store.PARTS)]
    assert (len(part_syncs) >= 4) if durable else (part_syncs == [])
    synced.clear()
    sink.close("completed")
    assert any(p.endswith(STREAM_TMP) for p in synced)  # the dataset itself always is, before its rename


def test_an_offloaded_write_failure_fails_the_compiled_run_and_keeps_its_rows(tmp_path, monkeypatch):
    calls = []
    real = dataset.ParquetSink.write

    def write(self, block):
        calls.append(len(block["t"]))
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(self, block)

    monkeypatch.setattr(dataset.ParquetSink, "write", write)
    from smaexp.compiled.executor import CompiledSteps
    seconds = 3.5 * CompiledSteps.block_rows / 1000  # four blocks: the third write fails
    out = execute(load_spec(THESIS / "sine_pi.yaml", [f"duration={seconds:g}", "outputs.executor=compiled"]),
                  tmp_path)
    assert out.meta["executor"] == "compiled" and len(calls) == 3
    assert out.meta["status"] == "failed" and "No space left" in out.meta["reason"]
    assert not (out.run_dir / STREAM_TMP).exists()
    rows = store.signals_rows(out.run_dir)
    assert rows == sum(calls[:2]) == out.meta["n_samples"]  # every row the sink received is kept
    t = store.read_signals_table(out.run_dir).column("t").to_numpy()
    assert np.array_equal(t, np.arange(rows) * 1e-3)


def test_a_stream_that_fails_mid_run_is_dropped_and_the_parts_merged(tmp_path, monkeypatch):
    calls = []
    real = streamed.StreamedDataset._write

    def failing(self, table):
        calls.append(table.num_rows)
        if len(calls) == 1:
            raise OSError(5, "Input/output error")
        return real(self, table)

    monkeypatch.setattr(streamed.StreamedDataset, "_write", failing)
    sink = _fill(tmp_path, 150_000)
    assert sink._stream.stream is None and not (tmp_path / STREAM_TMP).exists()
    assert sink.close("completed") == 150_000  # merged from the parts
    t = pq.read_table(tmp_path / store.SIGNALS).column("t").to_numpy()
    assert np.array_equal(t, np.arange(150_000) * 1e-3)


def test_parts_removed_in_the_background_are_gone_after_wait(tmp_path):
    sink = _fill(tmp_path, 30_000, background_cleanup=True)
    assert sink.close("completed") == 30_000
    sink.wait()
    assert sorted(p.name for p in tmp_path.iterdir()) == [store.SIGNALS]
    # a run killed while they were being removed: the repair takes the leftover away too
    (tmp_path / dataset.PARTS_DONE).mkdir()
    (tmp_path / store.PARTS).mkdir()
    (tmp_path / store.SIGNALS).rename(tmp_path / store.PARTS / "part-00000.parquet")
    store.write_meta(tmp_path, {"run_id": "run-s", "status": "failed", "reason": "disk", "columns": {}})
    assert repair(tmp_path)["n_samples"] == 30_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["meta.json", store.SIGNALS]


def test_a_bool_channel_is_a_parquet_boolean_in_the_stream_the_parts_and_their_merge(tmp_path):
    chans = [Channel("t", "s", "time", "time"), Channel("x", "mm", "measurement", "x"),
             Channel("ok", "1", "safety", "a flag", dtype="bool")]
    sink = dataset.ParquetSink(tmp_path, flush_interval_s=1e9, part_rows=3, keep=["ok"])
    sink.open("r", chans, {})
    sink.write({"t": np.arange(4.0), "x": np.arange(4.0) * 2, "ok": np.array([1.0, 0.0, 1.0, np.nan])})
    sink.write({"t": np.arange(4.0, 6.0), "x": np.ones(2), "ok": np.array([1.0, 1.0])})
    sink.flush()
    want = [True, False, True, False, True, True]  # NaN (a fault row's flag) is false
    parts = sorted((tmp_path / dataset.PARTS).glob("part-*"))
    assert [dataset.read_part(p).column("ok").to_pylist() for p in parts] == [want[:4], want[4:]]
    assert sink.kept["ok"].tolist()[:3] == [1.0, 0.0, 1.0]  # the metrics' copies stay floats
    rows = sink.close("completed")
    table = pq.read_table(tmp_path / dataset.SIGNALS)
    assert rows == 6 and table.schema.field("ok").type == pa.bool_()
    assert table.schema.field("ok").metadata == {b"unit": b"1", b"role": b"safety", b"description": b"a flag"}
    assert table.column("ok").to_pylist() == want
    got = np.concatenate([b["ok"] for b in dataset.iter_signals(tmp_path, ["ok"])])
    assert got.tolist() == [float(w) for w in want]  # read back as float64 for the metrics
    # a killed run's parts, merged by the repair: the same column
    dead = tmp_path / "dead"
    dead.mkdir()
    sink = dataset.ParquetSink(dead, flush_interval_s=1e9, part_rows=2)
    sink.open("d", chans, {})
    sink.write({"t": np.arange(3.0), "x": np.zeros(3), "ok": np.array([0.0, 1.0, 0.0])})
    sink.flush()
    sink.discard_stream()
    assert dataset.compact(dead) == 3
    merged = pq.read_table(dead / dataset.SIGNALS)
    assert merged.schema.field("ok").type == pa.bool_() and merged.column("ok").to_pylist() == [False, True, False]


# -- parts written block by block -----------------------------------------------------------------

def _block(k: int, m: int) -> dict:
    steps = np.arange(k, k + m)
    return {"t": steps * 1e-3, "reference": steps * 0.5, "displacement": -steps * 1.0,
            "voltage": np.full(m, 2.0), "step": steps}


def _steps(table: pa.Table) -> list[int]:
    return np.rint(table.column("t").to_numpy() * 1e3).astype(int).tolist()


def test_the_sink_holds_no_block_once_it_is_written(tmp_path, monkeypatch):
    # the compiled loop hands each block over as views of a buffer it takes back once nothing
    # holds them (smaexp.compiled.buffers): a part's blocks used to be held until the part was
    # full (200 000 rows), so some 20 buffers were alive, each touched first inside a block
    import weakref

    monkeypatch.setattr(dataset, "ROW_GROUP_ROWS", 10)  # the stream holds no block either
    sink = dataset.ParquetSink(tmp_path, part_rows=1000, flush_interval_s=1e9)
    sink.open("r", CHANNELS, {})
    refs = []
    for i in range(5):
        block = _block(10 * i, 10)
        refs += [weakref.ref(a) for a in block.values()]
        sink.write(block)
        del block
    assert [r for r in refs if r() is not None] == []
    assert list((tmp_path / store.PARTS).glob("part-*")) == []  # the part is not full yet
    assert sink.close("completed") == 50
    assert _steps(pq.read_table(tmp_path / store.SIGNALS)) == list(range(50))


def test_a_part_is_complete_or_hidden_and_a_killed_sinks_full_parts_are_merged(tmp_path):
    sink = dataset.ParquetSink(tmp_path, part_rows=25, flush_interval_s=1e9)
    sink.open("r", CHANNELS, {})
    for i in range(7):  # parts close after the block that fills them: 30 rows, 30, then 10 open
        sink.write(_block(10 * i, 10))
    parts_dir = tmp_path / store.PARTS
    full = dataset.part_files(parts_dir)
    assert [dataset.rows_of(p) for p in full] == [30, 30] and sink.rows_written == 60
    assert [_steps(dataset.read_part(p)) for p in full] == \
        [list(range(30)), list(range(30, 60))]
    hidden = [p.name for p in parts_dir.iterdir() if p not in full]
    assert len(hidden) == 1 and hidden[0].startswith(".part-00002") and hidden[0].endswith(".tmp")
    # the process is killed here: the repair's merge takes the complete parts, and no leftover
    sink.discard_stream()
    assert dataset.compact(tmp_path) == 60
    assert not parts_dir.exists()
    assert _steps(pq.read_table(tmp_path / store.SIGNALS)) == list(range(60))


def test_a_part_that_cannot_be_written_loses_no_row_the_stream_has(tmp_path, monkeypatch):
    from smaexp.store import parts

    sink = dataset.ParquetSink(tmp_path, part_rows=25, flush_interval_s=1e9)
    sink.open("r", CHANNELS, {})
    sink.write(_block(0, 10))
    original = parts.PartWriter.write

    def full_disk(self, table):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(parts.PartWriter, "write", full_disk)
    with pytest.raises(OSError):
        sink.write(_block(10, 10))
    monkeypatch.setattr(parts.PartWriter, "write", original)
    assert [p.name for p in (tmp_path / store.PARTS).iterdir()] == []  # its temporary file removed
    assert sink.close("failed") == 20  # the streamed dataset held both blocks
    assert _steps(pq.read_table(tmp_path / store.SIGNALS)) == list(range(20))


def test_rows_that_never_reached_the_disk_are_not_in_the_metrics(tmp_path, monkeypatch):
    """A full disk: the stream's third row group fails. The run fails; its record is the two
    row groups on disk (the streamed part, readable as it is, merged by the close or the
    repair), and
    n_samples and the metrics describe those rows, not the copies the sink kept of every row
    it received (the close once said 98 s of a run whose dataset held none)."""
    real_groups = streamed.StreamedDataset._write_groups
    n_groups = []

    def third_fails(self, table):
        n_groups.append(table.num_rows)
        if len(n_groups) >= 3:
            raise OSError(28, "No space left on device")
        return real_groups(self, table)

    monkeypatch.setattr(streamed.StreamedDataset, "_write_groups", third_fails)
    out = execute(load_spec(THESIS / "sine_pi.yaml", ["duration=200", "outputs.executor=compiled",
                                                      "outputs.flush_interval_s=60"]), tmp_path)  # (no short group)
    assert out.meta["status"] == "failed" and "No space left" in out.meta["reason"]
    rows = store.signals_rows(out.run_dir)
    assert rows == out.meta["n_samples"] == 2 * dataset.ROW_GROUP_ROWS < 200_000
    t = np.concatenate([b["t"] for b in dataset.iter_signals(out.run_dir, ["t"])])
    assert np.array_equal(t, np.arange(rows) * 1e-3)   # the first rows, every one, in order
    monkeypatch.undo()
    # the loop saw the failure (its close merged the record) or its writer did after the last
    # block (the record is left in the parts' folder for the repair): either way those rows
    meta = repair(out.run_dir) if (out.run_dir / store.PARTS).exists() else out.meta
    assert meta["status"] == "failed" and meta["n_samples"] == rows
    assert pq.ParquetFile(out.run_dir / store.SIGNALS).metadata.num_rows == rows
    assert not (out.run_dir / store.PARTS).exists()
    assert meta["metrics"]["whole_run"]["n_samples"] == rows


def test_a_simulated_runs_meta_is_rewritten_at_most_once_per_flush_interval(tmp_path, monkeypatch):
    """Parts completed every few milliseconds (here by rows) each rewrote meta.json, and
    replacing it waited behind the dataset's own writeback: 8-28 ms of the writer thread each.
    A simulated run's heartbeat now comes at most once per ``outputs.flush_interval_s``: its
    meta.json is written at the start and at the close only, with every row counted."""
    from smaexp.run import session
    real_init, real_write = dataset.ParquetSink.__init__, store.write_meta

    def small_parts(self, *a, **kw):
        real_init(self, *a, **{**kw, "part_rows": 1000})

    writes = []

    def counted(run_dir, meta, **kw):
        writes.append(meta["status"])
        real_write(run_dir, meta, **kw)

    monkeypatch.setattr(dataset.ParquetSink, "__init__", small_parts)
    monkeypatch.setattr(session.store, "write_meta", counted)
    out = execute(load_spec(THESIS / "sine_pi.yaml", ["duration=10", "outputs.executor=python",
                                                      "outputs.flush_interval_s=60"]), tmp_path)
    assert out.meta["status"] == "completed" and out.meta["n_samples"] == 10_000
    assert writes == ["running", "completed"]   # (the old heartbeat: one more per part, ten)
    assert json.loads((out.run_dir / "meta.json").read_text())["n_samples"] == 10_000
