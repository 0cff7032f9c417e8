"""Short runs cheap (issue 20.3): a plain PI run on the Python loop imports none of the heavy
modules it does not use (numba: half a second of CPU; pandas, matplotlib, scipy), checked in
a fresh interpreter's ``sys.modules`` after a whole ``smaexp run``."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numba", "llvmlite", "pandas", "matplotlib", "scipy")


def _run_and_list_heavy(tmp_path: Path, code_before: str = "", **env) -> dict:
    code = textwrap.dedent(f"""
        import json, sys
        {code_before}
        from smaexp.cli import main
        rc = main(["run", "experiments/thesis/sine_pi.yaml", "--set", "duration=1",
                   "--data", {str(tmp_path / "data")!r}, "--quiet"])
        from pathlib import Path
        (run,) = Path({str(tmp_path / "data")!r}, "runs").iterdir()
        meta = run / "meta.json"
        print(json.dumps(dict(rc=rc, heavy=[m for m in {HEAVY!r} if m in sys.modules],
                              executor=json.loads(meta.read_text())["executor"])))
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, **env}, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_short_pi_run_imports_no_numba_pandas_matplotlib(tmp_path):
    got = _run_and_list_heavy(tmp_path)  # the suite's SMAEXP_WARMUP=0
    assert got["rc"] == 0 and got["executor"] == "python"
    assert got["heavy"] == []


def test_nor_with_the_warm_up_on_once_the_compiled_loop_is_known_to_be_in_the_cache(tmp_path):
    # the stamp a process leaves when it finds the loop in numba's cache (compiled.warmup):
    # with it a short run does not import numba to ask the cache
    cache = tmp_path / "numba"
    cache.mkdir()
    got = _run_and_list_heavy(tmp_path, "from smaexp.compiled import warmup; warmup._write_stamp()",
                              NUMBA_CACHE_DIR=str(cache), SMAEXP_WARMUP="1")
    assert got["rc"] == 0 and got["executor"] == "python"
    assert got["heavy"] == []


def test_the_console_keeps_openblas_from_spinning_unless_the_user_says_otherwise():
    # smaexp.cli.main: OpenBLAS's threads sleep at once instead of spinning 0.1 s of CPU
    code = textwrap.dedent("""
        import os, sys
        seen = []
        class Finder:  # notes the variable when numpy is first imported (--help imports it)
            def find_spec(self, name, path=None, target=None):
                if name == "numpy":
                    seen.append(os.environ.get("OPENBLAS_THREAD_TIMEOUT"))
        sys.meta_path.insert(0, Finder())
        from smaexp.cli import main
        main(["--help"])
        print(seen)
    """)
    for given, want in ((None, "4"), ("20", "20")):
        env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_THREAD_TIMEOUT"}
        if given is not None:
            env["OPENBLAS_THREAD_TIMEOUT"] = given
        out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                             env=env, timeout=120)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip().splitlines()[-1] == repr([want])  # set before numpy's import


def test_the_stamp_is_the_interpreters_not_the_name_it_was_started_by(tmp_path, monkeypatch):
    # `smaexp` (its script names .../bin/python3) and `python -m smaexp` (.../bin/python) are one
    # interpreter: one stamp, or each switch costs a short run numba's import
    from smaexp.compiled import warmup

    real = warmup.stamp_path()
    other = tmp_path / "python3-by-another-name"
    other.symlink_to(os.path.realpath(sys.executable))
    monkeypatch.setattr(sys, "executable", str(other))
    assert real is not None and warmup.stamp_path() == real


def test_the_command_map_names_every_command_of_every_module():
    # smaexp.cli builds only the named command's module (COMMANDS): the map must be the modules'
    import typer
    from typer.main import get_command_name

    from smaexp import cli
    from smaexp.cli import COMMANDS, MODULES

    found = {}
    for name in MODULES:
        one = typer.Typer()
        importlib.import_module(f"smaexp.cli.{name}").register(one)
        assert not one.registered_groups
        for info in one.registered_commands:
            found[info.name or get_command_name(info.callback.__name__)] = name
    assert found == COMMANDS
    assert [c.name or get_command_name(c.callback.__name__) for c in cli.app.registered_commands] \
        == list(COMMANDS)


def test_a_run_imports_no_other_command_module(tmp_path):
    others = [f"smaexp.cli.{m}" for m in ("catalog", "data", "view", "report", "kinds", "rig",
                                          "sweep", "tune", "twin")]
    code = textwrap.dedent(f"""
        import json, sys
        from smaexp.cli import main
        rc = main(["run", "experiments/thesis/sine_pi.yaml", "--set", "duration=1",
                   "--data", {str(tmp_path / "data")!r}, "--quiet"])
        print(json.dumps(dict(rc=rc, loaded=[m for m in {others!r} if m in sys.modules])))
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got == {"rc": 0, "loaded": []}


def test_importing_the_command_line_imports_no_typer_before_main_raises_the_gc_threshold():
    # main() raises the collector's threshold first, then imports typer and the command
    code = ("import gc, sys; t0 = gc.get_threshold(); import smaexp.cli; "
            "print(int('typer' in sys.modules), int(gc.get_threshold() == t0))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["0", "1"]


def test_the_console_process_freezes_its_objects_before_the_teardown(monkeypatch, capsys):
    # the interpreter's teardown would walk every object numba, typer and pydantic made
    # (0.69 s after a compiled run); a caller's main([...]) (a test, a script) is left alone
    import smaexp.cli as cli

    frozen = []
    monkeypatch.setattr(cli.gc, "freeze", lambda: frozen.append(True))
    assert cli.main(["--version"]) == 0
    assert frozen == []
    monkeypatch.setattr(sys, "argv", ["smaexp", "--version"])
    assert cli.main() == 0
    assert frozen == [True]
    assert "smaexp" in capsys.readouterr().out
