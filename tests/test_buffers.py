"""The compiled executor's row buffers come back only when nothing holds them
(smaexp.compiled.buffers): a sink that keeps the views it was given (as the dataset's parts
keep Arrow arrays over them) must find them unchanged after later blocks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from smaexp.build import build
from smaexp.compiled.buffers import Recycler
from smaexp.compiled.executor import CompiledSteps
from smaexp.loop.runner import StopFlag, run_loop
from smaexp.spec import load_spec
from smaexp.store.dataset import f64_array
from test_compiled import MemorySink, _same

ROOT = Path(__file__).resolve().parent.parent
PI_SINE = ROOT / "experiments" / "thesis" / "sine_pi.yaml"


def test_a_buffer_comes_back_only_once_no_view_of_it_is_left():
    r = Recycler((3, 8), keep=4)
    a = r.get()
    assert r.get() is not a  # `a` itself is held here
    view = a[1, :5]
    del a
    b = r.get()
    assert b is not view.base  # a view of it is held
    del view, b
    c = r.get()
    assert r.made == 2 and c.shape == (3, 8)  # both were free: the first is given back


def test_an_arrow_array_over_a_view_keeps_its_buffer():
    r = Recycler((2, 4), keep=4)
    a = r.get()
    a[0] = [1.0, 2.0, 3.0, 4.0]
    arrow = f64_array(a[0, :4])  # zero copy, as the parts and the stream take a block
    base = a
    del a
    others = []
    for _ in range(3):
        others.append(r.get())
        assert others[-1] is not base
        others[-1][:] = np.nan
    del base
    assert r.get() is not others[0] and r.made == 5  # the Arrow array still holds the first
    assert arrow.to_pylist() == [1.0, 2.0, 3.0, 4.0]
    del arrow, others
    r.get()
    assert r.made == 5  # every one free now: no new one


def test_beyond_keep_a_new_buffer_is_made_and_not_kept():
    r = Recycler((1, 2), keep=1)
    held = [r.get() for _ in range(3)]
    assert r.made == 3 and len({id(h) for h in held}) == 3
    r.resize((1, 4))
    assert r.get().shape == (1, 4)


class ViewSink:
    """Keeps the views the loop hands over, as they are (no copy)."""

    def __init__(self):
        self.blocks = []

    def write(self, block):
        self.blocks.append(dict(block))

    def columns(self):
        return {k: np.concatenate([b[k] for b in self.blocks]) for k in self.blocks[0]}


class DroppingSink:
    def __init__(self):
        self.rows = 0

    def write(self, block):
        self.rows += len(next(iter(block.values())))


def _run(sink, duration=9.0):
    loaded = load_spec(PI_SINE, [f"duration={duration}"])
    b = build(loaded)
    stop = StopFlag()
    ex = CompiledSteps(b.plant, b.controller, b.safety, stop, b.dt)
    res = run_loop(reference=b.reference, n_steps=b.n_steps, dt=b.dt, plant=b.plant,
                   controller=b.controller, safety=b.safety, sinks=[sink], seed=loaded.spec.seed,
                   stop=stop, executor=ex, block_rows=1000)
    assert res.status == "completed"
    return ex


def test_views_kept_by_a_sink_are_not_overwritten_by_later_blocks():
    copied, kept = MemorySink(), ViewSink()
    _run(copied)
    ex = _run(kept)
    assert len(kept.blocks) == 9
    _same(kept.columns(), copied.columns())  # fails if a held buffer were given back
    assert ex._bufs.made >= 9


def test_buffers_a_sink_lets_go_are_used_again():
    sink = DroppingSink()
    ex = _run(sink)
    assert sink.rows == 9000
    assert ex._bufs.made <= 3  # nine blocks in two or three buffers, not nine
