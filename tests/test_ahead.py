"""Work done ahead on the helper thread (smaexp.loop.ahead): the next block's reference in the
loop, the sensors' next normals in the compiled executor. The values must be those made without
it, bit for bit, whatever the blocks do; the helper thread must exist in a forked child."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

import numpy as np
from hypothesis import given, settings, strategies as st

from smaexp.build import build
from smaexp.compiled.executor import CompiledSteps
from smaexp.loop import ahead
from smaexp.loop.runner import TAPER_ROWS, StopFlag, block_end, run_loop
from smaexp.loop.steps import PythonSteps
from smaexp.spec import load_spec
from test_compiled import MemorySink, _same

ROOT = Path(__file__).resolve().parent.parent
PI_SINE = ROOT / "experiments" / "thesis" / "sine_pi.yaml"


def _run(cls, *, duration=9.0, block_rows=4096, max_block_wall_s=0.1, prefetch=None):
    loaded = load_spec(PI_SINE, [f"duration={duration}"])
    b = build(loaded)
    stop = StopFlag()
    ex = cls(b.plant, b.controller, b.safety, stop, b.dt)
    if prefetch is not None:
        ex.prefetch = prefetch
    sink = MemorySink()
    res = run_loop(reference=b.reference, n_steps=b.n_steps, dt=b.dt, plant=b.plant, controller=b.controller,
                   safety=b.safety, sinks=[sink], seed=loaded.spec.seed, stop=stop, executor=ex,
                   block_rows=block_rows, max_block_wall_s=max_block_wall_s)
    assert res.status == "completed"
    return sink.columns(), len(sink.blocks)


def test_the_compiled_loop_gives_the_same_bits_with_and_without_work_ahead():
    # 9 s in blocks of 4096 steps: one whole block, then the last 2 x 4096 steps in halving ones
    # (runner.block_end: 2452, 1226, 1024, 202), the sensors' normals drawn ahead in chunks of
    # 4096 across block edges
    on, n_on = _run(CompiledSteps, prefetch=True)
    off, n_off = _run(CompiledSteps, prefetch=False)
    assert n_on == n_off == 5
    _same(on, off)
    assert np.std(on["temperature"] - on["temperature_true"]) > 0  # the noise is there


@settings(deadline=None)
@given(block=st.integers(1, 70_000), whole=st.integers(0, 12), extra=st.integers(0, 140_000))
def test_blocks_cover_the_run_and_only_its_last_two_blocks_worth_halve(block, whole, extra):
    """runner.block_end: the blocks tile [0, n); before the last 2 x block steps every block is
    whole; after, each is half of what is left, none shorter than TAPER_ROWS but the last; a
    block of at most TAPER_ROWS (the Python loop's 1000) is never cut."""
    n = whole * block + extra % (3 * block + 5)  # a few blocks' worth, any remainder
    ends, k = [], 0
    while k < n:
        k1 = block_end(k, n, block)
        assert k < k1 <= n and k1 - k <= block
        if n - k >= 2 * block or block <= TAPER_ROWS:
            assert k1 - k == min(block, n - k)
        else:
            assert k1 - k == min(n - k, max(TAPER_ROWS, (n - k) // 2))
        ends.append(k1)
        k = k1
    assert ends == sorted(set(ends)) and (not ends or ends[-1] == n)
    assert len(ends) <= -(-n // max(block, 1)) + 2 + max(block // TAPER_ROWS, 1).bit_length()


class _Chunked(PythonSteps):
    """The Python stepper asking for the reference ahead, in calls of 100 steps."""
    prefetch = True
    chunk = 100


def test_a_block_that_ends_early_does_not_take_the_reference_made_ahead():
    # max_block_wall_s = 0: every block ends after its first call of 100 steps, so the
    # reference made ahead for [k1, k1 + block) is never the block that follows
    early, n_early = _run(_Chunked, duration=2.0, block_rows=1000, max_block_wall_s=0.0)
    whole, _ = _run(PythonSteps, duration=2.0, block_rows=1000)
    assert n_early == 20
    _same(early, whole)


def _in_child(q):
    q.put(ahead.submit(sum, [1, 2, 3]).result(timeout=10))


def test_the_helper_thread_is_made_again_in_a_forked_child():
    assert ahead.submit(pow, 2, 10).result(timeout=10) == 1024  # the parent's thread exists
    ctx = multiprocessing.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_in_child, args=(q,))
    p.start()
    p.join(30)
    assert p.exitcode == 0
    assert q.get(timeout=5) == 6
