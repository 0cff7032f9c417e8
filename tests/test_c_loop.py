"""The C yardstick of bench_scale.py (benchmarks/c_loop/pi_sine.c) builds, runs the PI sine's
work and tracks it: a yardstick that tripped or diverged would measure less work than smaexp's."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import c_loop  # noqa: E402

BLOCK, NCOL = 16384, 11


def _columns(path: Path, n: int) -> list[np.ndarray]:
    raw = np.fromfile(path)
    assert raw.size == n * NCOL   # every row of every column written
    cols: list[list[np.ndarray]] = [[] for _ in range(NCOL)]
    off = done = 0
    while done < n:
        m = min(BLOCK, n - done)
        for k in range(NCOL):
            cols[k].append(raw[off:off + m])
            off += m
        done += m
    return [np.concatenate(c) for c in cols]


@pytest.mark.skipif(not (shutil.which("cc") or shutil.which("gcc")), reason="no C compiler")
def test_c_loop_tracks_the_pi_sine(tmp_path):
    exe = c_loop.build(tmp_path)
    assert exe is not None
    out = tmp_path / "cols.bin"
    res = subprocess.run([str(exe), "40", str(out)], capture_output=True, text=True, check=True)
    assert "tripped 0" in res.stdout
    t, ref, disp, temp, v, d_true, t_true = _columns(out, 40000)[:7]
    assert t[1] - t[0] == pytest.approx(0.001) and t[-1] == pytest.approx(39.999)
    w = t >= 10.0
    rms = float(np.sqrt(np.mean((ref - d_true)[w] ** 2)))
    assert rms < 1.0                                   # it follows the 4-12 mm sinusoid
    assert d_true[w].max() > 10.0 and d_true[w].min() < 6.0
    assert 0.0 <= v.min() and v.max() <= 10.0          # the safety clamp holds
    assert 20.0 <= t_true.min() and t_true.max() < 120.0


def test_each_timed_run_writes_a_new_file_and_removes_it_after_its_timing(tmp_path, monkeypatch):
    """A run that overwrote the previous run's file freed its pages inside the timing: the 61 s
    runs paid for the 601 s runs' files and the yardstick read 4960x instead of 4280x."""
    out = tmp_path / "cols.bin"
    out.write_bytes(b"x" * 4096)          # a previous run's file
    seen = []

    def fake_run(cmd, **kwargs):
        seen.append(Path(cmd[2]).exists())  # at the start of the timed run
        Path(cmd[2]).write_bytes(b"y" * 4096)
        return subprocess.CompletedProcess(cmd, 0)

    monkeypatch.setattr(c_loop.subprocess, "run", fake_run)
    monkeypatch.setattr(c_loop, "settle", lambda: None)
    for _ in range(2):
        assert c_loop._wall(Path("pi_sine"), 61.0, out) >= 0.0
        assert not out.exists()           # removed after the timing, before the next run
    assert seen == [False, False]


def test_a_failing_benchmark_child_says_why(tmp_path):
    """bench_scale's children wrote to /dev/null: a run that failed (a full disk) printed only
    "... failed"; now the end of what it printed comes with it."""
    import bench_scale

    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration: 10\nreference:\n  kind: sine\n  frequency_hz: -1\n")
    with pytest.raises(SystemExit, match=r"failed \(exit 2\)\n    error: .*bad\.yaml:1: dt: required key is missing"):
        bench_scale.child_run(bad, 1.0, tmp_path / "data")
