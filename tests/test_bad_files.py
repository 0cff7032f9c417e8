"""Corrupt, truncated and missing files: one clear line, exit code 2, no traceback."""


import pytest

from smaexp.cli import main
from smaexp.errors import DataFileError
from smaexp.store import catalog as store
from smaexp.run.session import execute
from smaexp.spec import load_spec


@pytest.fixture
def a_run(small_spec, data_root):
    return execute(load_spec(small_spec, ["duration=0.5"]), data_root)


def _cli(capsys, *args):
    code = main(list(args))
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def test_truncated_parquet_is_detected(a_run, data_root, capsys):
    f = a_run.run_dir / "signals.parquet"
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataFileError, match="corrupt or truncated"):
        store.load_signals(a_run.run_dir)
    code, err = _cli(capsys, "view", a_run.run_id, "--data", str(data_root))
    assert code == 2 and "signals.parquet" in err and "corrupt or truncated" in err
    assert len(err.strip().splitlines()) == 1


def test_garbage_parquet_is_detected(a_run, data_root, capsys):
    (a_run.run_dir / "signals.parquet").write_bytes(b"PAR1 not really")
    code, err = _cli(capsys, "view", a_run.run_id, "--data", str(data_root))
    assert code == 2 and "corrupt or truncated" in err


def test_run_without_dataset(a_run, data_root, capsys):
    (a_run.run_dir / "signals.parquet").unlink()
    code, err = _cli(capsys, "view", a_run.run_id, "--data", str(data_root))
    assert code == 2 and "run has no dataset" in err


def test_corrupt_meta_is_listed_as_broken_and_shown_as_error(a_run, data_root, capsys):
    (a_run.run_dir / "meta.json").write_text("{ not json")
    assert [r["status"] for r in store.list_runs(data_root)] == ["broken"]
    code, err = _cli(capsys, "show", a_run.run_id, "--data", str(data_root))
    assert code == 2 and "meta.json is unreadable" in err


def test_spec_is_a_folder(tmp_path, capsys):
    code, err = _cli(capsys, "run", str(tmp_path), "--data", str(tmp_path / "d"))
    assert code == 2 and "is a folder" in err


def test_spec_is_binary(tmp_path, capsys):
    p = tmp_path / "x.yaml"
    p.write_bytes(b"\xff\xfe\x00\x01")
    code, err = _cli(capsys, "validate", str(p))
    assert code == 2 and "x.yaml" in err


@pytest.mark.parametrize("content, expect", [
    ("t,value\n0,1\n1,x\n", "non-numeric"),
    ("t,value\n", "no rows"),
    ("time,v\n0,1\n1,2\n", "has no column 't'"),
    ("t,value\n0,1\n0,2\n", "strictly increasing"),
])
def test_bad_reference_tables(tmp_path, capsys, small_spec, content, expect):
    (tmp_path / "ref.csv").write_text(content)
    spec = tmp_path / "t.yaml"
    spec.write_text(small_spec.read_text().replace(
        "{kind: sine, offset: 8.0, amplitude: 2.0, frequency_hz: 0.5}", "{kind: table, file: ref.csv}"))
    code, err = _cli(capsys, "run", str(spec), "--data", str(tmp_path / "d"))
    assert code == 2 and expect in err and "t.yaml:5: reference.file" in err
    assert len(err.strip().splitlines()) == 1
    assert not list((tmp_path / "d").glob("runs/*"))


def test_unknown_table_suffix(tmp_path, capsys, small_spec):
    (tmp_path / "ref.xlsx").write_text("t,value\n0,1\n")
    spec = tmp_path / "t.yaml"
    spec.write_text(small_spec.read_text().replace(
        "{kind: sine, offset: 8.0, amplitude: 2.0, frequency_hz: 0.5}", "{kind: table, file: ref.xlsx}"))
    code, err = _cli(capsys, "validate", str(spec))
    assert code == 2 and "unknown file type '.xlsx'" in err


def test_validate_reports_every_file(tmp_path, capsys, small_spec):
    bad = tmp_path / "bad.yaml"
    bad.write_text(small_spec.read_text().replace("seed: 3", "sed: 3").replace("dt: 0.002", "dt: -1"))
    code, err = _cli(capsys, "validate", str(small_spec), str(bad), str(tmp_path / "missing.yaml"))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 3
    assert any("sed" in l for l in lines) and any("dt" in l for l in lines) and any("missing.yaml" in l for l in lines)


# ---------------------------------------------------------------------------- issue 21 item 3

def _folder(data_root, run_id, meta_text=None, files=()):
    d = data_root / "runs" / run_id
    d.mkdir(parents=True)
    if meta_text is not None:
        (d / "meta.json").write_text(meta_text)
    for f in files:
        (d / f).mkdir() if f.endswith(".parts") else (d / f).write_text("x")
    return d


@pytest.mark.parametrize("meta_text, reason", [
    ("{ not json", "meta.json is unreadable (Expecting"),
    ("[1, 2]", "meta.json is unreadable (a JSON list, not an object)"),
    ("\"text\"", "a JSON str, not an object"),
    (None, "run folder has no meta.json"),
])
def test_a_broken_run_is_listed_with_its_reason_by_its_folders_id(data_root, capsys, meta_text, reason):
    rid = "20260101-000000-x-abcdef"
    _folder(data_root, rid, meta_text)
    (run,) = store.list_runs(data_root)
    assert run["status"] == "broken" and run["run_id"] == rid and reason in run["reason"]
    code = main(["runs", "--data", str(data_root), "--json"])
    import json
    listed = json.loads(capsys.readouterr().out)
    assert code == 0 and listed[0]["run_id"] == rid and listed[0]["reason"] and reason in listed[0]["reason"]
    assert main(["runs", "--data", str(data_root)]) == 0
    out = capsys.readouterr().out
    assert f"broken {rid}: " in out and reason in out


def test_a_run_is_listed_by_its_folders_id_even_if_meta_says_another(data_root):
    _folder(data_root, "20260101-000000-copy-abcdef",
            '{"run_id": "20251231-000000-orig-123456", "status": "completed", "name": "orig"}')
    (run,) = store.list_runs(data_root)
    assert run["run_id"] == "20260101-000000-copy-abcdef"
    assert run["meta_run_id"] == "20251231-000000-orig-123456"


def test_repair_says_why_it_cannot_repair_a_broken_run(data_root, capsys):
    _folder(data_root, "20260101-000000-x-abcdef", "{ not json", files=("signals.parts", "spec.yaml"))
    _folder(data_root, "20260101-000001-y-abcdef", "[]")
    code = main(["runs", "--repair", "--data", str(data_root)])
    captured = capsys.readouterr()
    err = captured.err
    assert code == 1  # a script sees that something is left to look at
    assert "broken" in captured.out  # the listing still follows
    lines = err.strip().splitlines()
    assert lines[0].startswith("cannot repair 20260101-000000-x-abcdef: meta.json is unreadable (")
    assert "signals.parts, spec.yaml" in lines[0] and "left as they are" in lines[0]
    assert lines[1].startswith("cannot repair 20260101-000001-y-abcdef: ") and "no rows" in lines[1]
    assert (data_root / "runs" / "20260101-000000-x-abcdef" / "signals.parts").is_dir()  # nothing removed


def test_repair_with_nothing_to_do_says_so(a_run, data_root, capsys):
    assert main(["runs", "--repair", "--data", str(data_root)]) == 0
    assert capsys.readouterr().err.startswith("nothing to repair")
