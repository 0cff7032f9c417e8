"""A process that runs many runs (a sweep's or a tune's worker) takes the compiled loop for short
runs too, once numba's cache holds it (smaexp.compiled.planning.runs_many): the loop is loaded
once per worker, not once per run."""

from __future__ import annotations

from pathlib import Path

import pytest

from smaexp.build import build
from smaexp.compiled import planning
from smaexp.compiled.planning import MIN_STEPS, MIN_STEPS_MANY, plan, runs_many
from smaexp.spec import load_spec

PI_SINE = Path(__file__).resolve().parent.parent / "experiments" / "thesis" / "sine_pi.yaml"


@pytest.fixture
def pi():
    return build(load_spec(PI_SINE, ["duration=20"]))  # (conftest unmarks the process after each test)


def test_short_runs_take_the_compiled_loop_in_a_process_that_runs_many(pi):
    n = 20_000
    assert n < MIN_STEPS["pid"]
    assert plan(pi.plant, pi.controller, pi.safety, n_steps=n).name == "python"  # one run: not worth it
    runs_many(lambda: True)
    assert plan(pi.plant, pi.controller, pi.safety, n_steps=n) == ("compiled", None, False)
    assert plan(pi.plant, pi.controller, pi.safety, n_steps=MIN_STEPS_MANY - 1).name == "python"
    assert plan(pi.plant, pi.controller, pi.safety, n_steps=n, want="python").name == "python"
    runs_many(lambda: False)  # a cold cache: the Python loop, and a warm-up for the points after
    got = plan(pi.plant, pi.controller, pi.safety, n_steps=n)
    assert got.name == "python" and got.short
    runs_many(None)
    assert planning._loop_cached is None and plan(pi.plant, pi.controller, pi.safety, n_steps=n).name == "python"


def test_a_sweep_point_marks_its_process(tmp_path, monkeypatch):
    from smaexp.loop.runner import StopFlag
    from smaexp.sweep import worker

    monkeypatch.setattr(planning, "_loop_cached", None)
    row, run_dir = worker.run_point(load_spec(PI_SINE, ["duration=2"]), tmp_path, None, StopFlag())
    assert row["status"] == "completed" and planning._loop_cached is worker.cache_ready


def test_the_forkserver_preload_loads_the_loop_without_leaving_a_thread():
    # smaexp.sweep.pool.PRELOAD: a forkserver forks every worker from this process's state, so
    # the preload must not leave threads behind (the work-ahead helper, smaexp.loop.ahead)
    import json
    import subprocess
    import sys

    from smaexp.sweep.pool import PRELOAD

    assert "smaexp.compiled.preload" in PRELOAD
    code = ("import json, threading\nfrom smaexp.compiled.warmup import cache_ready\n"
            "ready = bool(cache_ready())\nimport smaexp.compiled.preload as p\n"
            "from smaexp.compiled._loop_block import run_steps\n"
            "print(json.dumps([ready, p.LOADED, bool(run_steps.signatures), threading.active_count()]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         cwd=str(PI_SINE.parents[2]))
    assert out.returncode == 0, out.stderr
    ready, loaded, has_code, threads = json.loads(out.stdout.strip().splitlines()[-1])
    assert loaded == ready and has_code == ready  # loaded exactly when numba's cache holds it
    assert threads == 1
