"""Helpers shared by the test files (one copy each): the CLI in-process, run ids from its
output, a free TCP port, a closed loop on the simulated wire, and waiting for a run's parts."""

from __future__ import annotations

import json
import socket
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path

import pytest


def cli(capsys, *args) -> tuple[int, str, str]:
    """``smaexp ARGS`` in this process: (exit code, stdout, stderr)."""
    from smaexp.cli import main
    code = main([str(a) for a in args])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def run_ids_of(out: str) -> list[str]:
    """The run ids of the ``run <id> ...`` lines a command printed, in order."""
    return [line.split()[1] for line in out.splitlines() if line.startswith("run ")]


def run_id_of(out: str) -> str:
    """The run id of the first ``run <id> ...`` line."""
    ids = run_ids_of(out)
    assert ids, f"no 'run ...' line in {out!r}"
    return ids[0]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def closed_loop(ctrl, reference, dt, seed, **wire):
    """Drive the simulated wire (``SimulatedWire(seed=seed, **wire)``) with ``ctrl`` along
    ``reference``: the (reference, measurement before the step, command) of every step."""
    from smaexp.plants.sma import SimulatedWire
    plant = SimulatedWire(seed=seed, **wire)
    meas = plant.reset()
    ctrl.reset()
    out = []
    for k, r in enumerate(reference):
        cmd = ctrl.step(k * dt, float(r), meas, dt)
        out.append((r, meas, cmd))
        meas = plant.step(cmd["voltage"], dt)
    return out


def record_times(run_dir: Path) -> list[float]:
    """When each piece of a running (or killed) run's record reached the disk, in order: a
    part file's mtime, or each row group a stream-only run's streamed part lists in its log
    (``signals.parts/part-00000.stream.log``, :mod:`smaexp.store.salvage`)."""
    times = []
    for p in sorted(Path(run_dir).glob("signals.parts/part-*")):
        if p.suffix in (".arrow", ".parquet"):
            times.append(p.stat().st_mtime)
        elif p.suffix == ".log":
            for line in p.read_text().splitlines()[1:]:
                try:
                    times.append(json.loads(line)["unix"])
                except (ValueError, KeyError):
                    break  # (a line being written)
    return sorted(times)


def wait_for_parts(root: Path, proc: subprocess.Popen | None = None, parts: int = 1, *, runs: int = 1,
                   where: str = "runs/*", timeout: float = 60.0) -> list[Path]:
    """The run folders under ``root`` matching ``where`` once ``runs`` of them have ``parts``
    pieces of their record on disk (part files, or a streamed part's row groups:
    :func:`record_times`); fails if ``proc`` ends first or nothing is there within
    ``timeout`` s (a hang guard, not a timing claim)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        dirs = sorted(d for d in root.glob(where) if len(record_times(d)) >= parts)
        if len(dirs) >= runs:
            return dirs
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"run ended early: {proc.communicate()}")
        time.sleep(0.05)
    pytest.fail(f"no {runs} runs with {parts} parts under {root} within {timeout} s")


def assert_achieved_rate(rt: dict, dt: float) -> None:
    """A realtime block's ``achieved_hz`` is (steps - 1) intervals over the first to the last
    step's start; each step starts at or after its deadline and at most ``max_lateness_ms``
    after it, so the span is (steps - 1) dt give or take that lateness: the bound scales with
    the lateness this run measured, so a loaded machine cannot break it, and a rate computed
    wrongly (another span, another count) does."""
    span, late = (rt["steps"] - 1) * dt, rt["max_lateness_ms"] / 1000
    low, high = (rt["steps"] - 1) / (span + late), (rt["steps"] - 1) / max(span - late, 1e-9)
    assert low * (1 - 1e-6) <= rt["achieved_hz"] <= high * (1 + 1e-6), (rt, low, high)


@contextmanager
def child(args: list[str], **kw):
    """``subprocess.Popen(args)`` with text pipes, killed (and reaped) on the way out if it is
    still running: a test that signals a process signals this one, never its own session."""
    from tests.conftest import REPO
    kw.setdefault("cwd", REPO)
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
