"""Memory flat in run length (issue 12.1): the reference by blocks, the loop's seam, the
streaming merge of the parts, weights in parts, fit errors from the dataset.

Oracles: the whole-array evaluation of a signal (block-wise must give the same floats); a
plain list-based loop over a whole-array reference (the pre-block runner, written out here)
for the datasets; ``pa.concat_tables`` of the parts for the merge; the controller's own
identification-error log for ``fit_rms``; tracemalloc for "nothing grows with the run".
"""

from __future__ import annotations

import math
import os
import shutil
import tracemalloc
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smaexp import signals as S
from smaexp.build import build
from smaexp.errors import SpecError
from smaexp.protocols import Channel
from smaexp.run.repair import repair
from smaexp.store import dataset, catalog as store
from smaexp.store.artifacts import WeightsWriter, identification_fit
from smaexp.loop.reference import (NOT_FINITE, check_finite, evaluate, magnitude_bound)
from smaexp.loop.runner import channels_of, run_loop
from smaexp.run.session import execute
from smaexp.spec import loads_spec
from tests.conftest import SMALL_SPEC

SIGNALS = [
    S.Constant(value=2.5),
    S.Staircase(levels=[1.0, 4.0, 2.0], times=[0.3, 1.1]),
    S.Step(initial=1.0, final=3.0, time=0.5),
    S.Ramp(initial=1.0, slope=2.0, start=0.2, end=1.0),
    S.Sine(offset=8.0, amplitude=4.0, frequency_hz=0.05, phase_deg=-90),
    S.Triangle(offset=1.0, amplitude=2.0, frequency_hz=3.3, start=0.1),
    S.Square(offset=1.0, amplitude=1.0, frequency_hz=7.0, duty=0.3),
    S.Chirp(offset=5.0, amplitude=2.0, f0_hz=0.1, f1_hz=20.0, duration=1.5),
    S.SineProduct(),
    S.Table(time=[0.0, 0.4, 1.0, 1.7], value=[0.0, 3.0, -1.0, 2.0]),
    S.Sum([S.Sine(offset=1.0, amplitude=0.5, frequency_hz=2.0), S.Step(final=2.0, time=1.0)]),
]


# -- the reference by blocks ------------------------------------------------------------------

@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: type(s).__name__)
@settings(max_examples=15, deadline=None)
@given(cuts=st.lists(st.integers(1, 2999), max_size=12), dt=st.sampled_from([1e-3, 7e-4, 0.01]))
def test_block_evaluation_gives_the_whole_array_floats(sig, cuts, dt):
    n = 3000
    whole = np.asarray(sig(np.arange(n, dtype=np.float64) * dt), dtype=np.float64)  # as build did
    edges = [0, *sorted(set(cuts)), n]
    blocks = np.concatenate([evaluate(sig, dt, a, b) for a, b in zip(edges[:-1], edges[1:])])
    assert blocks.tobytes() == whole.tobytes()


@settings(max_examples=200, deadline=None)
@given(offset=st.floats(-1.7e308, 1.7e308), amplitude=st.floats(-1.7e308, 1.7e308),
       f=st.floats(1e-3, 1e306), t_end=st.floats(0.0, 1e6),
       kind=st.sampled_from([S.Sine, S.Triangle, S.Square]))
def test_a_finite_bound_proves_every_sample_finite(offset, amplitude, f, t_end, kind):
    sig = kind(offset=offset, amplitude=amplitude, frequency_hz=f)
    t = np.linspace(0.0, t_end, 257)
    with np.errstate(all="ignore"):
        v = sig(t)
    if magnitude_bound(sig, t_end) is not None:
        assert np.isfinite(v).all()


def test_bounds_of_every_kind_and_the_fallback_pass():
    for sig in SIGNALS:
        assert magnitude_bound(sig, 1e5) is not None, sig
    huge = S.Sine(offset=1.5e308, amplitude=1.5e308)          # overflows to inf at the crest
    assert magnitude_bound(huge, 10.0) is None
    assert check_finite(huge, 10_000, 1e-3) is not None
    big = S.Sine(offset=1e300, amplitude=1e300)                 # no bound, but finite
    assert magnitude_bound(big, 10.0) is None and check_finite(big, 10_000, 1e-3) is None

    class Custom(S.Signal):                                     # unknown: evaluated block by block
        def _eval(self, t):
            return np.where(t < 2.5, 1.0, np.nan)
    assert magnitude_bound(Custom(), 10.0) is None
    assert check_finite(Custom(), 10_000, 1e-3) == pytest.approx(2.5)


def test_non_finite_reference_is_a_spec_error_before_the_run_folder(tmp_path):
    spec = SMALL_SPEC.replace("{kind: sine, offset: 8.0, amplitude: 2.0, frequency_hz: 0.5}",
                              "{kind: sine, offset: 1.5e308, amplitude: 1.5e308, frequency_hz: 0.5}")
    with pytest.raises(SpecError, match=NOT_FINITE) as exc:
        execute(loads_spec(spec, "huge.yaml"), tmp_path / "data")
    assert exc.value.key == "reference"
    assert not list((tmp_path / "data").glob("runs/*"))


class _Plant:
    channels = [Channel("displacement", "mm", "measurement", ""), Channel("temperature", "degC", "measurement", "")]

    def reset(self, *, seed=None):
        return {"displacement": 0.0, "temperature": 20.0}

    def step(self, voltage, dt):
        return {"displacement": voltage, "temperature": 20.0}


class _Ctrl:
    channels = []

    def reset(self):
        pass

    def step(self, t, reference, meas, dt):
        return {"voltage": reference}


class _Keep:
    def __init__(self):
        self.blocks = []

    def write(self, block):
        self.blocks.append(block)


class _Null:
    def write(self, block):
        pass


def test_a_reference_that_escapes_the_checks_fails_the_run_in_the_loop():
    class Late(S.Signal):
        def _eval(self, t):
            return np.where(t < 0.5, 1.0, np.inf)
    sink = _Keep()
    res = run_loop(reference=Late(), n_steps=1000, dt=0.001, plant=_Plant(), controller=_Ctrl(),
                   safety=None, sinks=[sink], seed=0)
    assert res.status == "failed" and NOT_FINITE in res.reason and "t = 0.5 s" in res.reason
    t = np.concatenate([b["t"] for b in sink.blocks])
    assert res.n_steps == t.size == 500 and np.array_equal(t, np.arange(500) * 0.001)


_SECOND_SIGNAL_IN_A_WRITE = """
import json, os, signal
import numpy as np
from smaexp import signals as S
from smaexp.loop.runner import StopFlag, interrupts, run_loop
from tests.test_memory import _Ctrl, _Keep, _Plant

class Interrupting(_Keep):
    def write(self, block):
        super().write(block)
        if len(self.blocks) == 3:
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)

first, second = Interrupting(), _Keep()
flag = StopFlag()
with interrupts(flag):
    res = run_loop(reference=S.Constant(value=1.0), n_steps=100_000, dt=1e-3, plant=_Plant(),
                   controller=_Ctrl(), safety=None, sinks=[first, second], seed=0, stop=flag,
                   block_rows=100)
print(json.dumps(dict(status=res.status, reason=res.reason, n_steps=res.n_steps,
                      steps=[np.concatenate([b["step"] for b in k.blocks]).tolist() for k in (first, second)])))
"""


def test_a_second_signal_inside_a_sink_write_gives_every_sink_every_row_once():
    """The second Ctrl-C lands while a block is being handed over: it takes effect once every
    sink has the block (formerly a block could reach one sink and not the next, or be written
    twice by the final hand-over). In a child process: its signals are its own, never this
    test session's."""
    import json
    import subprocess
    import sys

    from tests.conftest import REPO
    out = subprocess.run([sys.executable, "-c", _SECOND_SIGNAL_IN_A_WRITE], capture_output=True, text=True,
                         cwd=REPO, timeout=300)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["status"] == "aborted" and "cleanup skipped" in res["reason"]
    for steps in res["steps"]:
        assert steps == list(range(res["n_steps"]))
    assert 300 <= res["n_steps"] < 100_000


def _peak_traced(n: int) -> int:
    tracemalloc.start()
    try:
        run_loop(reference=S.Sine(offset=1.0, amplitude=1.0, frequency_hz=1.0), n_steps=n, dt=1e-3,
                 plant=_Plant(), controller=_Ctrl(), safety=None, sinks=[_Null()], seed=0)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_the_loop_keeps_nothing_that_grows_with_the_run():
    """Ten times the steps, the same peak: no per-step list or whole-run array (the former
    runner's reference list alone was 32 bytes a step, 2.9 MB here)."""
    short, long = _peak_traced(10_000), _peak_traced(100_000)
    assert long - short < 500_000, (short, long)


# -- the same datasets as the former runner ------------------------------------------------------

def _former_loop(b, seed):
    """The runner as it was: the whole reference as one list, one Python list of rows."""
    n, dt = b.n_steps, b.dt
    ref = np.asarray(b.reference(np.arange(n, dtype=np.float64) * dt), dtype=np.float64).tolist()
    meas = b.plant.reset(seed=seed)
    b.controller.reset()
    metas, cmds = [], []
    for k in range(n):
        t = k * dt
        cmd = dict(b.controller.step(t, ref[k], meas, dt))
        cmd["voltage"] = b.safety.check(t, meas, cmd["voltage"])
        metas.append(meas)
        cmds.append(cmd)
        if b.safety.trip is not None:
            break
        meas = b.plant.step(cmd["voltage"], dt)
    cols = {"t": np.arange(len(metas)) * dt, "reference": np.asarray(ref[:len(metas)])}
    for c in b.channels[2:]:
        src = cmds if c.name in cmds[0] else metas
        cols[c.name] = np.array([row[c.name] for row in src], dtype=np.float64)
    return cols


INVERSE = """\
name: inv
seed: 5
duration: 8.0
dt: 0.004
reference: {kind: staircase, levels: [30.0, 90.0, 60.0], times: [2.0, 5.0]}
plant: {kind: simulated_wire}
controller: {kind: identify_kp, adapt_range_mm: [1.0, 15.0]}
outputs: {weights_every_s: 0.1}
"""


@pytest.mark.parametrize("text", [SMALL_SPEC, INVERSE], ids=["pid_sine", "inverse_kp_staircase"])
def test_datasets_equal_the_former_runners(tmp_path, text):
    loaded = loads_spec(text, "spec.yaml")
    out = execute(loaded, tmp_path / "data")
    got = pq.read_table(out.run_dir / "signals.parquet")
    want = _former_loop(build(loads_spec(text, "spec.yaml")), loaded.spec.seed)
    assert got.column_names == list(want)
    for name, col in want.items():
        assert got.column(name).to_numpy().tobytes() == col.tobytes(), name


def _former_identification_rms(e, d, t_last, last_s=None, window=None):
    """The controllers' former identification_rms over their per-step error log, on the
    dataset's whole columns (e = model_error, d = displacement)."""
    if window is not None:
        e = np.where((window[0] <= d) & (d <= window[1]), e, np.nan)
    if last_s is not None and e.size and t_last > 0:
        dt = t_last / max(e.size - 1, 1)
        e = e[-max(int(round(last_s / dt)), 1):]
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e * e))) if e.size else math.nan


def test_fit_errors_from_the_dataset_match_the_former_per_step_log(tmp_path):
    text = INVERSE.replace("{kind: staircase, levels: [30.0, 90.0, 60.0], times: [2.0, 5.0]}",
                           "{kind: sine, offset: 55.0, amplitude: 35.0, frequency_hz: 0.1}")
    loaded = loads_spec(text, "spec.yaml")
    b = build(loaded)
    out = execute(loaded, tmp_path / "data", built=b)
    df = store.load_signals(out.run_dir)
    e, d, t_last = df["model_error"].to_numpy(), df["displacement"].to_numpy(), df["t"].iloc[-1]
    tail = d[-len(d) // 4:]
    assert 0 < np.mean((tail >= 1.0) & (tail <= 15.0)) < 1  # the window matters here
    fit = identification_fit(out.run_dir, b.controller.adapt_range)
    assert fit["fit_rms_window_s"] == t_last / 4.0
    want = _former_identification_rms(e, d, t_last, t_last / 4.0, (1.0, 15.0))
    assert fit["fit_rms"] == pytest.approx(want, rel=1e-13)
    assert fit["fit_rms_whole_run"] == pytest.approx(_former_identification_rms(e, d, t_last), rel=1e-13)
    assert fit["fit_rms"] != pytest.approx(fit["fit_rms_whole_run"], rel=1e-3)
    # from the columns the data sink kept (what the run's close uses): the same floats, no read
    cols = {"t": df["t"].to_numpy(), "model_error": e, "displacement": d}
    assert identification_fit(out.run_dir, b.controller.adapt_range, cols) == fit
    assert identification_fit(out.run_dir, b.controller.adapt_range, {"t": cols["t"]}) == fit  # too few: read
    (model_file,) = (out.run_dir / "models").glob("*.json")
    import json
    prov = json.loads(model_file.read_text())["provenance"]
    assert prov["fit_rms"] == fit["fit_rms"] and prov["fit_rms_whole_run"] == fit["fit_rms_whole_run"]
    # the column the fit reads is what the controller documents: measured minus a-priori predicted
    assert np.array_equal(e, df["temperature"].to_numpy() - df["model_prediction"].to_numpy(), equal_nan=True)
    w = pq.read_table(out.run_dir / "weights.parquet")
    assert w.num_rows == 80 and w.schema.metadata[b"smaexp.kind"] == b"kp"


# -- the merge of the parts ------------------------------------------------------------------------

def _sink_with_parts(run_dir, n_rows, part_rows, stream=False):
    """A sink with ``n_rows`` in parts; without ``stream`` its streamed dataset is dropped, so
    that its close merges the parts (what `smaexp runs --repair` does)."""
    chans = channels_of("mm", _Plant(), _Ctrl())
    sink = store.ParquetSink(run_dir, part_rows=part_rows, flush_interval_s=1e9)
    sink.open("run-x", chans, {})
    rng = np.random.default_rng(1)
    k = 0
    while k < n_rows:
        m = min(int(rng.integers(1, 3000)), n_rows - k)
        steps = np.arange(k, k + m)
        sink.write({"t": steps * 1e-3, "reference": rng.normal(size=m), "displacement": rng.normal(size=m),
                    "temperature": np.full(m, 20.0), "voltage": rng.normal(size=m), "step": steps})
        k += m
    sink.flush()
    if not stream:
        sink.discard_stream()
    return sink


def test_compact_streams_parts_into_whole_row_groups(tmp_path):
    sink = _sink_with_parts(tmp_path, 150_000, part_rows=7000)
    parts = sorted((tmp_path / store.PARTS).glob("part-*"))
    assert len(parts) > 10
    want = pa.concat_tables([dataset.read_part(p) for p in parts])
    assert sink.close("completed") == 150_000
    f = pq.ParquetFile(tmp_path / store.SIGNALS)
    assert [f.metadata.row_group(i).num_rows for i in range(f.metadata.num_row_groups)] == [65536, 65536, 18928]
    got = f.read()
    assert got.equals(want)
    md = got.schema.metadata
    assert md[b"smaexp.run_id"] == b"run-x" and md[b"smaexp.status"] == b"completed"
    assert got.schema.field("displacement").metadata[b"unit"] == b"mm"
    assert not (tmp_path / store.PARTS).exists()
    assert store.signals_rows(tmp_path) == 150_000 and dataset.last_value(tmp_path, "t") == 149.999
    batches = list(store.iter_signals(tmp_path, ["t"]))
    assert max(b["t"].size for b in batches) <= store.ROW_GROUP_ROWS
    assert np.array_equal(np.concatenate([b["t"] for b in batches]), want.column("t").to_numpy())


def test_an_interrupted_merge_leaves_the_parts_and_no_dataset(tmp_path, monkeypatch):
    _sink_with_parts(tmp_path, 140_000, part_rows=20_000)
    before = {p.name: p.read_bytes() for p in (tmp_path / store.PARTS).iterdir()}
    calls = []

    def failing(self, table, row_group_size=None):
        calls.append(table.num_rows)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return original(self, table, row_group_size=row_group_size)

    original = pq.ParquetWriter.write_table
    monkeypatch.setattr(pq.ParquetWriter, "write_table", failing)
    with pytest.raises(OSError):
        store.compact(tmp_path, {"smaexp.status": "completed"})
    assert not (tmp_path / store.SIGNALS).exists()
    assert [p.name for p in tmp_path.iterdir() if p.name != store.PARTS] == []  # no temporary file left
    assert {p.name: p.read_bytes() for p in (tmp_path / store.PARTS).iterdir()} == before
    monkeypatch.undo()
    assert store.compact(tmp_path) == 140_000  # and the merge can be done again (`runs --repair`)


# -- weights in parts ------------------------------------------------------------------------------

class _Drains:
    """The drain_weights() contract: the records made since the last call."""
    kind, weights_every_s = "glomap", 0.1

    def __init__(self, t, W):
        self.t, self.W, self.i, self.made = t, W, 0, 0

    def weight_names(self):
        return [f"c{k}" for k in range(self.W.shape[1])]

    def record(self, m):  # the controller runs on and records m more rows
        self.made = min(self.made + m, self.t.size)

    def drain_weights(self):
        out = (self.t[self.i:self.made], self.W[self.i:self.made])
        self.i = self.made
        return out


def test_weights_stream_in_parts_and_merge_to_the_whole_history(tmp_path):
    t = np.arange(40) * 0.1
    W = np.random.default_rng(0).normal(size=(40, 3))
    ctrl = _Drains(t, W)
    writer = WeightsWriter(ctrl, tmp_path, "run-w")
    for m in (3, 0, 5, 1):
        ctrl.record(m)
        writer.collect()
        ctrl.record(m)
        writer.collect()
        writer.flush()
    assert len(list((tmp_path / "weights.parts").glob("part-*"))) == 3  # none for nothing
    ctrl.record(100)
    assert writer.close() == "weights.parquet"
    got = pq.read_table(tmp_path / "weights.parquet")
    assert got.column_names == ["t", "c0", "c1", "c2"]
    assert np.array_equal(got.column("t").to_numpy(), t)
    assert np.array_equal(np.column_stack([got.column(c).to_numpy() for c in got.column_names[1:]]), W)
    assert got.schema.metadata[b"smaexp.run_id"] == b"run-w" and not (tmp_path / "weights.parts").exists()
    (tmp_path / "e").mkdir()
    WeightsWriter(_Drains(t[:0], W[:0]), tmp_path / "e", "run-e").close()  # no record at all
    assert pq.read_table(tmp_path / "e" / "weights.parquet").column_names == ["t", "c0", "c1", "c2"]


def _write_weights(run_dir, fail_stream=False, streams=None):
    t = np.arange(30) * 0.1
    W = np.random.default_rng(2).normal(size=(30, 4))
    ctrl = _Drains(t, W)
    writer = WeightsWriter(ctrl, run_dir, "run-s", durable=False)
    if fail_stream:
        writer._stream.failed = True  # as after a stream that raised: the parts are the record
    for m in (7, 11, 5):
        ctrl.record(m)
        writer.collect()
        writer.flush()
        assert (writer._stream.stream is not None) == (not fail_stream if streams is None else streams)
    ctrl.record(100)
    assert writer.close() == "weights.parquet"
    assert sorted(p.name for p in run_dir.iterdir()) == ["weights.parquet"]  # no parts, no stream left
    return pq.read_table(run_dir / "weights.parquet"), t, W


def test_streamed_weights_close_merges_nothing_and_equal_the_merged_file(tmp_path, monkeypatch):
    (tmp_path / "merged").mkdir()
    merged, t, W = _write_weights(tmp_path / "merged", fail_stream=True)

    def no_merge(*a, **k):
        raise AssertionError("the close merged the parts")

    monkeypatch.setattr(dataset, "compact", no_merge)
    (tmp_path / "streamed").mkdir()
    streamed, _, _ = _write_weights(tmp_path / "streamed")
    assert streamed.equals(merged) and streamed.schema.metadata == merged.schema.metadata
    assert np.array_equal(streamed.column("t").to_numpy(), t)
    assert np.array_equal(np.column_stack([streamed.column(c).to_numpy() for c in streamed.column_names[1:]]), W)


def test_a_failing_weights_stream_falls_back_to_the_parts(tmp_path, monkeypatch):
    from smaexp.store import streamed

    def broken(self, table):
        raise OSError("disk full")

    monkeypatch.setattr(streamed.StreamedDataset, "add", broken)
    got, t, W = _write_weights(tmp_path, streams=False)
    assert np.array_equal(got.column("t").to_numpy(), t)
    assert np.array_equal(np.column_stack([got.column(c).to_numpy() for c in got.column_names[1:]]), W)


def test_wide_weights_merge_in_row_groups_bounded_in_bytes(tmp_path, monkeypatch):
    # KP's weights are 1 + K(K+1)/2 columns (191 for K = 19): row groups of 65536 rows were
    # 100 MB held by the merge at a long run's close (sine_kp 6000 s: 328 -> 444 MiB peak)
    monkeypatch.setattr(dataset, "ROW_GROUP_BYTES", 64 * 1024)  # so that a small test shows it
    n, k = 5000, 190
    t = np.arange(n) * 0.1
    W = np.random.default_rng(1).normal(size=(n, k))
    ctrl = _Drains(t, W)
    writer = WeightsWriter(ctrl, tmp_path, "run-wide")
    for _ in range(10):
        ctrl.record(n // 10)
        writer.collect()
        writer.flush()
    writer.close()
    f = pq.ParquetFile(tmp_path / "weights.parquet")
    rows = dataset.rows_per_group(k + 1)
    assert rows == 1024  # the floor: 64 KiB / (8 B x 191) is 42 rows
    assert [f.metadata.row_group(g).num_rows for g in range(f.metadata.num_row_groups)] == \
        [1024] * 4 + [n - 4 * 1024]
    got = f.read()
    assert np.array_equal(got.column("t").to_numpy(), t)
    assert np.array_equal(np.column_stack([got.column(c).to_numpy() for c in got.column_names[1:]]), W)
    monkeypatch.undo()
    assert dataset.rows_per_group(191) == 4 * 2**20 // (8 * 191)  # K = 19: 2744 rows, 4 MiB
    assert dataset.rows_per_group(8) == dataset.ROW_GROUP_ROWS


def test_an_inverse_controllers_run_imports_no_pandas(tmp_path):
    # pyarrow's pa.array and pq.read_table import pandas on their first call: the weights'
    # table and their merge at the close used them (about 45 MB of peak memory and 0.5 s)
    import json
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(f"""
        import json, sys
        from smaexp.run import session
        from smaexp.spec import load_spec
        out = session.execute(load_spec("experiments/thesis/sine_kp.yaml", ["duration=3"]), {str(tmp_path)!r})
        print(json.dumps(dict(pandas="pandas" in sys.modules, weights=out.meta["artifacts"]["weights"])))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         cwd=str(Path(__file__).resolve().parents[1]), env=dict(os.environ, SMAEXP_EXECUTOR="python"))
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["weights"] == "weights.parquet"
    assert not got["pandas"], "the run imported pandas"


def test_repair_merges_parts_left_by_a_killed_run(tmp_path):
    data = tmp_path / "data"
    out = execute(loads_spec(INVERSE, "spec.yaml"), data)
    run_dir = out.run_dir
    df = store.load_signals(run_dir)
    w = pq.read_table(run_dir / "weights.parquet")
    # what a SIGKILL leaves: dataset and weights in parts, a `running` meta of a process gone
    for parts, target in ((store.PARTS, store.SIGNALS), ("weights.parts", "weights.parquet")):
        (run_dir / parts).mkdir()
        shutil.move(run_dir / target, run_dir / parts / "part-00000.parquet")
    for stale in (".signals.parquet.stream.tmp", ".weights.parquet.stream.tmp"):  # no footer
        (run_dir / stale).write_bytes(b"PAR1 and no footer")
    meta = store.read_meta(run_dir)
    meta.update(status="running", process={"pid": 2 ** 22 + 1, "host": meta["process"]["host"]})
    store.write_meta(run_dir, meta)
    repaired = repair(run_dir)
    assert repaired["status"] == "aborted" and repaired["n_samples"] == len(df)  # (ux: a repaired kill is aborted)
    assert store.load_signals(run_dir).equals(df)
    assert pq.read_table(run_dir / "weights.parquet").equals(w)
    assert not (run_dir / "weights.parts").exists()
    assert not list(run_dir.glob(".*.tmp"))
    assert math.isfinite(out.meta["metrics"]["rms_error"])


# -- the close of a long run: metrics from the file, without pandas ---------------------------

@settings(max_examples=60, deadline=None)
@given(values=st.lists(st.one_of(st.none(), st.floats(allow_nan=False)), max_size=70),
       cut=st.integers(0, 70), typ=st.sampled_from(["float64", "float32", "int64"]))
def test_float_values_equal_arrow_to_numpy(values, cut, typ):
    if typ == "int64":
        values = [None if v is None else int(max(min(v, 1e15), -1e15)) for v in values]
    arr = pa.array(values, type=pa.float64()).cast(getattr(pa, typ)())
    arr = arr.slice(min(cut, len(arr)) // 2, max(0, len(arr) - cut))  # an offset into buffers
    got = dataset.float_values(arr)
    want = arr.cast(pa.float64()).to_numpy(zero_copy_only=False)  # the oracle (nulls: NaN)
    assert got.dtype == np.float64 and len(got) == len(arr)
    np.testing.assert_array_equal(got, want)
    assert not got.flags.writeable


def test_a_long_runs_close_reads_its_metrics_from_the_file_without_pandas(tmp_path):
    # the column copies kept for the metrics are capped (KEPT_BYTES): past the cap, a run's
    # close reads them from the file; pyarrow's to_numpy imported pandas there (45 MB of a
    # 6000 s run's peak). The cap is lowered in a child so that a 2 s run goes past it; the
    # metrics must be those of the in-memory path
    import json
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(f"""
        import json, sys
        from smaexp.run import session
        from smaexp.spec import loads_spec
        spec = {SMALL_SPEC!r}
        kept = session.execute(loads_spec(spec), {str(tmp_path / "a")!r}).meta["metrics"]
        session.KEPT_BYTES = 64
        read = session.execute(loads_spec(spec), {str(tmp_path / "b")!r}).meta["metrics"]
        print(json.dumps(dict(pandas="pandas" in sys.modules, same=kept == read, rms=read.get("rms_error"))))
    """)
    env = dict(os.environ, SMAEXP_EXECUTOR="python")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["rms"] is not None and got["same"]
    assert not got["pandas"], "the run imported pandas"
