"""Metrics from a dataset read a chunk at a time (smaexp.metrics.chunks) against
``metrics.summary`` on the whole arrays as the oracle: the same floats for any chunking, with
steps, skip and window; the chunk-invariant sum against ``math.fsum`` (exactly rounded)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smaexp.metrics import core as M
from smaexp.metrics.chunks import summary_chunks
from smaexp.protocols import Channel
from smaexp.store import catalog as store
from smaexp.run.scoring import tracking_metrics
from smaexp.signals import Staircase


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]), (k, a[k], b[k])


def _chunked(t, r, y, cuts):
    edges = sorted(set(int(c) for c in cuts if 0 < c < len(t)))
    return lambda: zip(np.split(t, edges), np.split(r, edges), np.split(y, edges))


def _staircase_run(n=6000, dt=0.01, seed=0, nan_every=None):
    """A staircase reference and a first-order response with noise (the thesis's step runs)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    r = Staircase(levels=[2.0, 8.0, 4.0, 12.0, 6.0], times=[5.0, 20.0, 32.0, 45.0])(t)
    y = np.empty(n)
    y[0] = 2.0
    a = dt / 0.8
    for k in range(1, n):
        y[k] = y[k - 1] + a * (r[k - 1] - y[k - 1])
    y = y + rng.normal(0.0, 0.02, n)
    if nan_every:
        y[::nan_every] = np.nan
    return t, r, y


T, R, Y = _staircase_run(nan_every=97)


@settings(max_examples=60, deadline=None)
@given(cuts=st.lists(st.integers(1, 5999), max_size=15),
       skip=st.sampled_from([0.0, 3.0, 21.5]),
       window=st.sampled_from([None, (1.0, 55.0), (19.0, 33.0), (44.99, 60.0)]),
       steps=st.booleans())
def test_chunked_summary_equals_summary(cuts, skip, window, steps):
    kw = dict(skip=skip, window=window, steps=steps)
    _same(summary_chunks(_chunked(T, R, Y, cuts), **kw), M.summary(T, R, Y, **kw))


@pytest.mark.filterwarnings("ignore:overflow encountered")
@settings(max_examples=80, deadline=None)
@given(data=st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True),
                               st.floats(allow_nan=True, allow_infinity=True)), min_size=1, max_size=40),
       cuts=st.lists(st.integers(1, 39), max_size=6), skip=st.sampled_from([0.0, 0.05]))
def test_chunks_all_finite_or_not_and_errors_that_overflow_equal_summary(data, cuts, skip):
    """The chunked pass skips the copies of a chunk whose samples are all finite: the same
    floats as summary() whatever the values, also where r - y of two finite values overflows
    to inf (1e308 - -1e308) and where no sample at all is finite."""
    r = np.array([a for a, _ in data])
    y = np.array([b for _, b in data])
    t = np.arange(r.size) * 0.01
    _same(summary_chunks(_chunked(t, r, y, cuts), skip=skip), M.summary(t, r, y, skip=skip))


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_an_overflowing_error_counts_as_summary_counts_it():
    t = np.arange(4) * 0.1
    r = np.array([1e308, 1.0, 2.0, 3.0])
    y = np.array([-1e308, 1.5, 2.0, 2.0])  # every sample finite; r - y = inf at the first
    got = summary_chunks(_chunked(t, r, y, []))
    assert got["max_error"] == math.inf and got["n_samples"] == 4
    _same(got, M.summary(t, r, y))


def test_steps_that_cross_many_chunks_and_chunks_holding_many_steps():
    t, r, y = _staircase_run(n=3000, dt=0.02, seed=3)
    for cuts in (range(1, 3000), [1499], range(0, 3000, 7)):   # one sample a chunk; two; many
        _same(summary_chunks(_chunked(t, r, y, cuts), steps=True, band=0.05, tail=0.3),
              M.summary(t, r, y, steps=True, band=0.05, tail=0.3))


def test_chunked_sum_is_chunk_invariant_and_close_to_the_exact_sum():
    x = np.random.default_rng(5).normal(1.0, 3.0, 3 * M.SUM_CHUNK + 12345)
    whole = M.ChunkedSum()
    whole.add(x)
    pieces = M.ChunkedSum()
    for part in np.array_split(x, 37):
        pieces.add(part)
    assert pieces.sum() == whole.sum() and pieces.n == x.size
    assert abs(whole.sum() - math.fsum(x)) <= 1e-12 * math.fsum(np.abs(x))
    small = x[:1000]
    acc = M.ChunkedSum()
    acc.add(small)
    assert acc.mean() == np.mean(small)  # up to one chunk: exactly numpy's mean


def test_run_metrics_from_a_dataset_of_many_row_groups(tmp_path):
    """A dataset as the sink writes it (parts, then row groups of 65536 rows): the session's
    metrics read it a row group at a time and equal summary() on the whole columns."""
    t, r, y = _staircase_run(n=150_000, dt=0.0004, seed=1, nan_every=1001)
    chans = [Channel("t", "s", "time", ""), Channel("reference", "mm", "reference", ""),
             Channel("displacement", "mm", "measurement", "")]
    sink = store.ParquetSink(tmp_path, part_rows=20_000, flush_interval_s=1e9)
    sink.open("run-m", chans, {})
    for a in range(0, t.size, 4000):
        sink.write({"t": t[a:a + 4000], "reference": r[a:a + 4000], "displacement": y[a:a + 4000]})
    assert sink.close("completed") == t.size
    meta = {"tracks": "displacement", "reference": "step", "controller": "pid"}
    got = tracking_metrics(tmp_path, meta, "mm")
    want = M.summary(t, r, y, steps=True, skip=10.0)  # a step run's default window
    assert got["tracks"] == "displacement" and got["unit"] == "mm" and got["window"]["skip_s"] == 10.0
    _same({k: got[k] for k in want}, want)
    assert got["n_steps"] == want["n_steps"] == 3 and got["n_ignored"] == want["n_ignored"] > 0
    whole = M.error_stats(t, r, y)
    _same({k: got["whole_run"][k] for k in ("rms_error", "max_error", "mean_error", "n_samples")},
          {k: whole[k] for k in ("rms_error", "max_error", "mean_error", "n_samples")})
    # the same block as run_summary on the whole columns, from the folder and from a table (an import's)
    from smaexp.metrics.windows import run_summary
    whole_arrays = run_summary({"t": t, "reference": r, "displacement": y}, meta, reference_unit="mm")
    assert got == whole_arrays
    assert tracking_metrics(store.read_signals_table(tmp_path), meta, "mm") == whole_arrays


def test_window_errors_are_summarys():
    with pytest.raises(ValueError, match="window"):
        summary_chunks(_chunked(T, R, Y, []), window=(3.0, 1.0))
    with pytest.raises(ValueError, match="skip"):
        summary_chunks(_chunked(T, R, Y, []), skip=-1.0)
