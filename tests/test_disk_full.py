"""A full disk, as a lab user meets it: one readable line naming the run and what is kept, the
exit code of a failed run (1), and a repair that says it cannot finish, keeps everything, and
finishes once there is space (checked by hand on a 30 MB tmpfs; here the writes are made to
fail where the disk would)."""

from __future__ import annotations

import errno
from pathlib import Path

import pyarrow.parquet as pq

from smaexp.cli import main
from smaexp.fileio import os_reason
from smaexp.run import repair as R
from smaexp.run import session as S
from smaexp.run.session import execute
from smaexp.spec import load_spec
from smaexp.store import catalog as store
from smaexp.store.artifacts import WEIGHTS_FILE, WEIGHTS_PARTS

THESIS = Path(__file__).resolve().parent.parent / "experiments" / "thesis"
PYARROW_ENOSPC = "Error writing bytes to file. Detail: [errno 28] No space left on device"


def _full(*_a, **_k):
    raise OSError(errno.ENOSPC, PYARROW_ENOSPC)  # as pyarrow raises it


def test_os_reason_names_a_full_disk_whoever_raised_it():
    assert os_reason(OSError(errno.ENOSPC, PYARROW_ENOSPC)) == "the disk is full (No space left on device)"
    assert os_reason(OSError(errno.EIO, "x")) == "the disk failed to read or write (Input/output error)"
    assert os_reason(OSError(errno.ENOENT, "gone")) == "No such file or directory"
    assert os_reason(OSError("no errno at all")) == "no errno at all"


def test_a_full_disk_that_also_stops_meta_json_is_one_line_with_the_rows_kept_and_exit_1(
        tmp_path, monkeypatch, capsys):

    def close_on_a_full_disk(run_dir, *a, **k):  # the dataset's close and meta.json both fail
        monkeypatch.setattr(S.store, "write_meta", _full)
        _full()

    monkeypatch.setattr(S, "_close", close_on_a_full_disk)
    code = main(["run", str(THESIS / "sine_pi.yaml"), "--set", "duration=2", "--data", str(tmp_path), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 1  # a run that failed, as any other (not 2: a user error)
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"error: {tmp_path}") and "the disk is full (No space left on device)" in err
    assert "rows on disk are kept" in err and "smaexp runs --repair" in err
    assert "Error writing bytes" not in err  # pyarrow's text is not the user's


def test_a_repair_on_a_full_disk_says_so_keeps_everything_and_finishes_once_there_is_space(
        tmp_path, monkeypatch, capsys):
    out = execute(load_spec(THESIS / "sine_kp.yaml", ["duration=3"]), tmp_path)
    run_dir = out.run_dir
    want = store.read_signals_table(run_dir)
    weights = pq.read_table(run_dir / WEIGHTS_FILE)
    # what a killed adaptive run leaves: the dataset's parts and the weights' parts
    for name, parts in ((store.SIGNALS, store.PARTS), (WEIGHTS_FILE, WEIGHTS_PARTS)):
        (run_dir / parts).mkdir()
        (run_dir / name).rename(run_dir / parts / "part-00000.parquet")
    meta = store.read_meta(run_dir)
    meta.update(status="running", process={"pid": 2 ** 22 + 1, "host": meta["process"]["host"]})
    store.write_meta(run_dir, meta)

    real_compact = R.compact

    def weights_on_a_full_disk(run_dir, *a, **k):  # the dataset merges, then the disk is full
        if k.get("parts_dir") == WEIGHTS_PARTS:
            _full()
        return real_compact(run_dir, *a, **k)

    monkeypatch.setattr(R, "compact", weights_on_a_full_disk)
    assert main(["runs", "--repair", "--data", str(tmp_path)]) == 1
    line = capsys.readouterr().err.strip().splitlines()[0]
    assert line.startswith(f"cannot repair {out.run_id}: the disk is full (No space left on device)")
    assert "nothing is lost" in line
    assert (run_dir / WEIGHTS_PARTS).is_dir() and store.signals_rows(run_dir) == want.num_rows

    monkeypatch.undo()  # space again: the same command finishes what it began
    assert main(["runs", "--repair", "--data", str(tmp_path)]) == 0
    assert capsys.readouterr().err.startswith(f"repaired {out.run_id}: aborted, {want.num_rows} samples")
    assert store.read_signals_table(run_dir).equals(want)
    assert pq.read_table(run_dir / WEIGHTS_FILE).equals(weights)
    assert not (run_dir / WEIGHTS_PARTS).exists() and store.read_meta(run_dir)["n_samples"] == want.num_rows
