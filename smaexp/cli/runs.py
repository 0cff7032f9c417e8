"""``smaexp run`` and ``validate``: running specs (``runs`` and ``show`` are in :mod:`.catalog`)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import SmaexpError, SpecError
from .common import DataOpt, SetOpt, fmt, headline, with_unit
from .progress import StderrLine, bar


class Progress(StderrLine):
    """A one-line progress bar on stderr, for runs longer than a second on a terminal."""

    def __init__(self, enabled: bool, duration_s: float):
        self.enabled = enabled
        self.duration_s = duration_s
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.first: tuple[float, float] | None = None  # (time, simulated s) at the first block

    def __call__(self, k: int, n: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        frac = k / n if n else 1.0
        sim = frac * self.duration_s
        if self.first is None:  # the speed from the loop's first block on (not the start-up,
            self.first = (now, sim)  # nor a wait for numba's first compilation)
        span = now - self.first[0]
        last = n > 0 and k >= n  # the run's last block: drawn whatever the throttle (ends at 100 %)
        if now - self.t0 < 1.0 or span <= 0 or (now - self.last < 0.2 and not last):
            return
        self.last = now
        speed = (sim - self.first[1]) / span
        self.redraw(f"{bar(frac)} {100 * frac:5.1f}%  {sim:7.1f}/{self.duration_s:.1f} s  {speed:6.1f}x real time")

    done = StderrLine.close


def _signal_number(name: str) -> int:
    import signal
    try:
        return int(signal.Signals[name])
    except KeyError:
        return int(signal.SIGINT)


def metrics_lines(met: dict, note: str | None = None) -> list[str]:
    """The run summary's metrics: the run's quantity with its unit and window, then the whole
    run's (``metrics`` of meta.json, :func:`smaexp.metrics.windows.run_summary`); for a run
    without metrics, why (``note``: meta.json's ``metrics_note``)."""
    from ..metrics.windows import window_text

    if not met:
        return [f"metrics  none: {note}"] if note else []
    where = "over " + window_text(met.get("window"))
    u = str(met.get("unit") or "")
    track = (f"rms_error {with_unit(met.get('rms_error'), u)}, max_error "
             f"{with_unit(met.get('max_error'), u)}")
    rms, mx, what = headline(met)
    if what == "model":
        out = [f"metrics  model_rms_error {rms}, model_max_error {mx}  {where}",
               f"         ({met.get('model_quantity')})",
               f"         {track}  ({met.get('quantity')}; same window)"]
    else:
        out = [f"metrics  {track}  {where}"]
        if met.get("tracks", "displacement") != "displacement":
            out.append(f"         ({met.get('quantity')})")
    if "n_steps" in met:
        out.append(f"         steps in the window: {met['n_steps']}")
    for d in ("heating", "cooling"):
        k = f"{d}_rise_time"
        if met.get(k) is not None:
            out.append(f"         {d} steps: rise time {with_unit(met[k], 's')} (mean), overshoot "
                       f"{with_unit(met.get(d + '_overshoot_pct'), '%')} (max), settling time "
                       f"{with_unit(met.get(d + '_settling_time'), 's')} (mean; n/a: not settled)")
    whole = met.get("whole_run") or {}
    if whole and (met.get("window") or {}).get("skip_s"):
        span = (f" (t = {fmt(whole['from_s'])}-{fmt(whole['to_s'])} s)"
                if whole.get("from_s") is not None else "")
        what_whole = "temperature loop, whole run" if what == "model" else "whole run"
        out.append(f"         {what_whole}{span}: rms_error {with_unit(whole.get('rms_error'), u)}, "
                   f"max_error {with_unit(whole.get('max_error'), u)}")
    return out


def register(app: typer.Typer) -> None:
    @app.command()
    def run(spec: Annotated[Path, typer.Argument(help="experiment spec (YAML)", metavar="SPEC")],
            set_: SetOpt = None,
            data: DataOpt = Path("data"),
            rerun: Annotated[Optional[list[str]], typer.Option(
                "--rerun", metavar="TARGET",
                help="stream to Rerun: save[=PATH] (default RUN/recording.rrd) | spawn | connect[=URL] (repeatable)")] = None,
            quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress bar")] = False) -> None:
        """Run an experiment spec and store its dataset in DATA/runs/<run_id>/."""
        from ..run.session import execute
        from ..spec import load_spec

        loaded = load_spec(spec, set_ or [])
        progress = Progress(enabled=not quiet and sys.stderr.isatty(), duration_s=loaded.spec.duration)
        try:
            out = execute(loaded, data, rerun=rerun or [], on_block=progress,
                          on_note=lambda line: typer.echo(f"note: {line}", err=True))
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
            typer.echo(f"loop     {loop['wall_s']:.3f} s wall, {loop['real_time_factor']:.0f}x real time"
                       f" ({m.get('executor', 'python')})")
        for line in metrics_lines(m.get("metrics") or {}, m.get("metrics_note")):
            typer.echo(line)
        for w in m.get("warnings") or []:
            typer.echo(f"warning: {w}", err=True)
        for t in _saved_recordings(loaded, rerun or [], out.run_dir):
            typer.echo(f"recording {t}")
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
        spec it names, each with the suite's overrides. A fragment (a file a spec includes, e.g.
        a plant: `{kind: simulated_wire, ...}`) is checked as that section."""
        from ..analysis.report import load_suite
        from ..build import build
        from ..spec import load_spec
        from ..spec.yamlfile import parse_yaml, read_spec_text

        bad: list[SmaexpError] = []

        def check_fragment(path: Path, section: str) -> None:
            from ..spec import loads_spec
            body = {"reference": "{kind: constant, value: 0}", "plant": "{kind: simulated_wire}",
                    "controller": "{kind: open_loop_voltage}"}
            body[section] = "{include: " + json.dumps(str(Path(path).resolve())) + "}"
            text = "name: fragment\nduration: 1\ndt: 0.01\n" + "".join(f"{k}: {v}\n" for k, v in body.items())
            try:
                loaded = loads_spec(text, f"(a spec including {path})", list(set_ or []))
                loaded.data_root = data
                build(loaded)
                typer.echo(f"ok       {path} (a {section} fragment)")
            except SmaexpError as err:
                bad.append(err)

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
            section = _fragment_section(raw)
            if section is not None:  # a fragment: checked as that section of a minimal spec
                check_fragment(s, section)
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


def _fragment_section(raw) -> str | None:
    """The section a fragment file is (by its ``kind``), or None for a spec or a suite."""
    if not isinstance(raw, dict) or "kind" not in raw or "duration" in raw or "runs" in raw:
        return None
    from ..spec.describe import kinds
    for section in ("plant", "controller", "reference"):
        if any(k.name == raw["kind"] for k in kinds(section)):
            return section
    return None


def _saved_recordings(loaded, rerun: list[str], run_dir: Path) -> list[Path]:
    """The .rrd files the run wrote (``--rerun save`` and the spec's ``outputs.rerun``)."""
    from ..viewer.targets import parse_rerun_targets

    try:
        targets = parse_rerun_targets(list(loaded.spec.outputs.rerun) + list(rerun), run_dir)
    except SmaexpError:
        return []
    return [t.path for t in targets if t.kind == "save" and t.path is not None and Path(t.path).exists()]
