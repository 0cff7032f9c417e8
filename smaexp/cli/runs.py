"""``smaexp run``, ``validate``, ``runs``, ``show``: running specs and looking at stored runs."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import SmaexpError, SpecError

DataOpt = Annotated[Path, typer.Option("--data", help="data root (runs go to DATA/runs/<run_id>)")]
SetOpt = Annotated[Optional[list[str]], typer.Option("--set", help="override a spec field: key.path=value (repeatable)")]


class Progress:
    """A one-line progress bar on stderr, for runs longer than a second on a terminal."""

    def __init__(self, enabled: bool, duration_s: float):
        self.enabled = enabled
        self.duration_s = duration_s
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.shown = False

    def __call__(self, k: int, n: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.t0 < 1.0 or now - self.last < 0.2:
            return
        self.last = now
        frac = k / n if n else 1.0
        bar = "#" * int(30 * frac)
        sim = frac * self.duration_s
        speed = sim / (now - self.t0)
        sys.stderr.write(f"\r[{bar:<30}] {100 * frac:5.1f}%  {sim:7.1f}/{self.duration_s:.1f} s  {speed:6.1f}x real time")
        sys.stderr.flush()
        self.shown = True

    def done(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _signal_number(name: str) -> int:
    import signal
    try:
        return int(signal.Signals[name])
    except KeyError:
        return int(signal.SIGINT)


def _fmt_metric(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def register(app: typer.Typer) -> None:
    @app.command()
    def run(spec: Annotated[Path, typer.Argument(help="experiment spec (YAML)")],
            set_: SetOpt = None,
            data: DataOpt = Path("data"),
            rerun: Annotated[Optional[list[str]], typer.Option(
                "--rerun", help="stream to Rerun: save[=PATH] | spawn | connect[=URL] (repeatable)")] = None,
            quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress bar")] = False) -> None:
        """Run an experiment spec and store its dataset in DATA/runs/<run_id>/."""
        from ..run.session import execute
        from ..spec import load_spec

        loaded = load_spec(spec, set_ or [])
        progress = Progress(enabled=not quiet and sys.stderr.isatty(), duration_s=loaded.spec.duration)
        try:
            out = execute(loaded, data, rerun=rerun or [], on_block=progress)
        except KeyboardInterrupt:  # before the run started: nothing was recorded
            progress.done()
            typer.echo("interrupted before the run started; nothing recorded", err=True)
            raise typer.Exit(130)
        finally:
            progress.done()
        m = out.meta
        typer.echo(f"run      {out.run_id}  ({m['status']}{': ' + m['reason'] if m.get('reason') else ''})")
        dataset = out.run_dir / "signals.parquet"
        if not dataset.exists():
            dataset = out.run_dir / "signals.parts"
        typer.echo(f"dataset  {dataset}  ({m['n_samples']} samples)")
        loop = m.get("loop") or {}
        if loop.get("real_time_factor"):
            typer.echo(f"loop     {loop['wall_s']:.3f} s wall, {loop['real_time_factor']:.0f}x real time")
        met = m.get("metrics") or {}
        if met:
            unit = met.get("unit", "")
            main = [k for k in ("rms_error", "max_error") if k in met]
            typer.echo("metrics  " + ", ".join(f"{k} {_fmt_metric(met[k])} {unit}" for k in main))
        if (m.get("streaming") or {}).get("problems"):
            for p in m["streaming"]["problems"]:
                typer.echo(f"warning: streaming: {p}", err=True)
        if m["status"] == "failed":
            raise typer.Exit(1)
        if m.get("interrupt"):
            raise typer.Exit(128 + _signal_number(m["interrupt"]))
        if m["status"] == "aborted":
            raise typer.Exit(3)

    @app.command()
    def validate(specs: Annotated[list[Path], typer.Argument(help="spec files or suite files")],
                 set_: SetOpt = None,
                 data: DataOpt = Path("data")) -> None:
        """Check specs without running them (all problems, one line each).

        A suite file (a mapping with `runs:`, as `smaexp report` takes) is checked with every
        spec it names, each with the suite's overrides."""
        from ..analysis.report import load_suite
        from ..build import build
        from ..spec import load_spec
        from ..spec.yamlfile import parse_yaml, read_spec_text

        bad: list[SmaexpError] = []

        def check(path: Path, overrides: list[str], shown: str) -> None:
            try:
                loaded = load_spec(path, overrides)
                loaded.data_root = data
                build(loaded)
                typer.echo(f"ok       {shown}")
            except SmaexpError as err:
                bad.append(err)

        for s in specs:
            try:
                raw, _ = parse_yaml(read_spec_text(s), str(s))
            except SmaexpError as err:
                bad.append(err)
                continue
            if isinstance(raw, dict) and "runs" in raw and "duration" not in raw:
                try:
                    suite = load_suite(s)
                except SmaexpError as err:
                    bad.append(err)
                    continue
                for e in suite.entries:
                    check(e.spec, list(e.overrides) + list(set_ or []),
                          f"{e.spec}" + (f" (suite {s}: {' '.join(e.overrides)})" if e.overrides else f" (suite {s})"))
            else:
                check(s, list(set_ or []), str(s))
        if bad:
            raise SpecError(problems=[p for e in bad for p in (e.problems if isinstance(e, SpecError) and e.problems else [e])])

    @app.command("runs")
    def runs_(data: DataOpt = Path("data"),
              as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
              repair: Annotated[bool, typer.Option("--repair", help="merge the parts of incomplete runs "
                                                   "(killed, crashed) into signals.parquet and close them")] = False) -> None:
        """List the stored runs."""
        from ..run import store
        from ..run.store import list_runs

        if repair:
            for r in list_runs(data):
                if r["status"] in ("incomplete", "aborted", "failed") and (Path(r["path"]) / store.PARTS).is_dir():
                    m = store.repair(Path(r["path"]))
                    typer.echo(f"repaired {r['run_id']}: {m['n_samples']} samples", err=True)
        rows = list_runs(data)
        if as_json:
            keep = ("run_id", "name", "status", "reason", "start_time", "end_time", "seed", "controller",
                    "plant", "n_samples", "spec_hash", "metrics", "path")
            typer.echo(json.dumps([{k: r.get(k) for k in keep} for r in rows], indent=2))
            return
        if not rows:
            typer.echo(f"no runs in {Path(data) / 'runs'}")
            return
        head = f"{'run id':<44} {'status':<10} {'controller':<18} {'samples':>8} {'rms':>9} {'max':>9}"
        typer.echo(head)
        for r in rows:
            met = r.get("metrics") or {}
            rms = met.get("rms_error")
            mx = met.get("max_error")
            typer.echo(f"{r['run_id']:<44} {r['status']:<10} {str(r.get('controller') or r.get('kind') or '-'):<18} "
                       f"{r.get('n_samples', 0) or 0:>8} {'' if rms is None else f'{rms:.4g}':>9} "
                       f"{'' if mx is None else f'{mx:.4g}':>9}")

    @app.command()
    def show(run: Annotated[str, typer.Argument(help="run id (or unique prefix/suffix) or run folder")],
             data: DataOpt = Path("data"),
             as_json: Annotated[bool, typer.Option("--json")] = False) -> None:
        """Show a run's meta, metrics and files."""
        from ..run import store

        d = store.find_run(data, run)
        meta = store.read_meta(d)
        meta["status"] = store.effective_status(meta)
        if as_json:
            typer.echo(json.dumps(meta, indent=2))
            return
        for key in ("run_id", "name", "status", "reason", "start_time", "end_time", "seed", "spec_hash",
                    "plant", "controller", "reference", "n_samples"):
            if meta.get(key) not in (None, ""):
                typer.echo(f"{key:<12} {meta[key]}")
        git = (meta.get("environment") or {}).get("git") or {}
        if git.get("commit"):
            typer.echo(f"{'git':<12} {git['commit'][:12]}{' (dirty)' if git.get('dirty') else ''}")
        if meta.get("trip"):
            typer.echo(f"{'trip':<12} {meta['trip']['reason']}")
        met = meta.get("metrics") or {}
        if met:
            typer.echo("metrics")
            for k, v in met.items():
                typer.echo(f"  {k:<24} {_fmt_metric(v)}")
        typer.echo("files")
        for f in sorted(d.iterdir()):
            typer.echo(f"  {f}")
