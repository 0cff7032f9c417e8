"""``smaexp tune``: an Optuna study whose trials are runs over references x seeds."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from ..errors import UsageError
from ..fileio import finite_json
from .common import fmt
from .runs import DataOpt, SetOpt, _signal_number
from .progress import StderrLine, bar, clock


class TuneProgress(StderrLine):
    """Trials done / total and the best so far on stderr: a redrawn bar on a terminal, else
    one line per trial."""

    def __init__(self, total: int, done: int, enabled: bool, tty: bool):
        self.total, self.done, self.enabled, self.tty = total, done, enabled, tty
        self.failed = self.running = 0
        self.best: float | None = None
        self.t0 = time.perf_counter()

    def __call__(self, kind: str, info: Any) -> None:
        if kind == "run":
            what = info[0]
            self.running += what == "started"
            self.running -= what == "finished"
        elif kind == "trial":
            if not info["interrupted"]:
                self.done += 1
            self.failed += info["state"] == "FAIL" and not info["interrupted"]
            if info["value"] is not None and (self.best is None or info["value"] < self.best):
                self.best = info["value"]
            if self.enabled and not self.tty:
                params = " ".join(f"{k}={fmt(v)}" for k, v in info["params"].items())
                tail = fmt(info["value"]) if info["state"] == "COMPLETE" else (info["reason"] or "")
                self.line(f"[{self.done}/{self.total}] trial {info['number']} {info['state']}  "
                          f"{params}  {tail}")
        if self.enabled and self.tty:
            best = "n/a" if self.best is None else f"{self.best:.4g}"
            self.redraw(f"{bar(self.done / self.total if self.total else 1.0)} {self.done}/{self.total} trials "
                        f"({self.failed} failed), best {best}, {self.running} runs in flight  "
                        f"{clock(time.perf_counter() - self.t0)}   ")


def _dumps(obj: Any) -> str:
    return json.dumps(finite_json(obj), allow_nan=False, indent=2)


def _table(records: list[dict], keys: list[str], reasons: bool) -> str:
    cols = ["trial", "state", "value"] + keys + (["reason"] if reasons else [])
    cells = [cols] + [[str(r["number"]), r["state"] + (" (interrupted)" if r["interrupted"] else ""),
                       fmt(r["value"])] + [fmt(r["params"].get(k)) for k in keys]
                      + ([r["reason"] or ""] if reasons else []) for r in records]
    width = [max(len(row[i]) for row in cells) for i in range(len(cols))]
    return "\n".join("  " + "  ".join(v.ljust(w) for v, w in zip(row, width)).rstrip() for row in cells)


def _show(name: str, data: Path, as_json: bool) -> None:
    from ..tune import study_history

    info, records = study_history(data, name)
    if as_json:
        typer.echo(_dumps({"study": name, "definition": info.get("definition"), "trials": records}))
        return
    d = info.get("definition") or {}
    keys = [p["key"] for p in d.get("params", [])] or sorted({k for r in records for k in r["params"]})
    typer.echo(f"study    {name}: {d.get('spec', '?')}, {d.get('objective', '?')} {d.get('metric', '?')} "
               f"over {len(d.get('references') or [None])} reference(s) x {len(d.get('seeds') or [])} seed(s)")
    typer.echo(_table(records, keys, reasons=True))


def register(app: typer.Typer) -> None:
    @app.command()
    def tune(spec: Annotated[Optional[Path], typer.Argument(help="experiment spec (YAML)")] = None,
             param: Annotated[Optional[list[str]], typer.Option(
                 "--param", help="KEY=LO..HI[:log] (a float), KEY=LO..HI:int, or KEY=a,b,c (a categorical, "
                 "values as --set reads them): one tuned spec key (repeatable)")] = None,
             references: Annotated[Optional[Path], typer.Option(
                 "--references", help="YAML list of {duration: S, reference: {...}, other --set keys}: each "
                 "trial runs on every entry (default: the spec's own reference)")] = None,
             seeds: Annotated[int, typer.Option("--seeds", min=1, help="seeds per reference: the spec's "
                                                "seed and the next N-1")] = 1,
             trials: Annotated[int, typer.Option("--trials", min=1, help="trials in the study in all (a "
                                                 "resumed study runs only the missing ones)")] = 20,
             objective: Annotated[str, typer.Option("--objective", help="aggregate of the runs' metric: "
                                                    "median, mean or max")] = "median",
             metric: Annotated[str, typer.Option("--metric", help="windowed run metric to minimise "
                                                 "(rms_error, max_error, ...)")] = "rms_error",
             study: Annotated[Optional[str], typer.Option(
                 "--study", help="study name: DATA/tuning/NAME/ (default: the spec file's name)")] = None,
             sampler: Annotated[str, typer.Option("--sampler", help="tpe, cmaes or random")] = "tpe",
             sampler_seed: Annotated[int, typer.Option("--sampler-seed", help="the sampler's seed (the "
                                                       "same seed gives the same trials)")] = 0,
             set_: SetOpt = None,
             skip: Annotated[Optional[float], typer.Option(
                 "--skip", help="score the error over t >= S s only (else each run's default window)")] = None,
             jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="local worker processes (and "
                                               "trials asked at a time)")] = 1,
             dask: Annotated[Optional[str], typer.Option(
                 "--dask", help="run on the Dask scheduler at ADDRESS (tcp://host:port), or local:N")] = None,
             output: Annotated[Optional[Path], typer.Option(
                 "--output", "-o", help="write the best parameters to FILE as a spec fragment (include: FILE)")] = None,
             show: Annotated[Optional[str], typer.Option("--show", help="print the history of study NAME "
                                                         "and exit")] = None,
             top: Annotated[int, typer.Option("--top", min=1, help="rows of the best-trials table")] = 10,
             data: DataOpt = Path("data"),
             as_json: Annotated[bool, typer.Option("--json", help="print the result as strict JSON: study, "
                                                   "best_params, best_value, n_trials, n_new, objective")] = False,
             quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress on stderr")] = False) -> None:
        """Tune SPEC's --param keys with Optuna: each trial runs SPEC on every reference x seed
        (normal runs in DATA/runs, reused by spec hash) and scores the --objective of their
        windowed --metric. The study lives in DATA/tuning/NAME/ (journal.log opens in
        optuna-dashboard); the same command with more --trials resumes it.

        Exit code 0 with a best trial, 1 when no trial completed, 130 when interrupted."""
        from ..tune import prepare_tune, run_tune, write_fragment

        if show is not None:
            _show(show, data, as_json)
            return
        if spec is None:
            raise UsageError("give the SPEC to tune (or --show NAME)", key="SPEC")
        if dask is None:
            from ..compiled.planning import wanted
            wanted(None)
        name = study or spec.stem
        setup = prepare_tune(spec, param or [], study=name, references=references, n_seeds=seeds,
                             fixed=set_ or [], metric=metric, objective=objective, skip_s=skip,
                             data_root=data, remote=dask is not None)
        if not as_json:
            where = f"Dask {dask}" if dask else f"{jobs} local worker{'s' if jobs > 1 else ''}"
            typer.echo(f"tune     study {name}: {trials} trials, {setup.runs_per_trial} run{'s' if setup.runs_per_trial > 1 else ''} each "
                       f"({len(setup.references)} reference{'s' if len(setup.references) > 1 else ''} x "
                       f"{len(setup.seeds)} seed{'s' if len(setup.seeds) > 1 else ''}), "
                       f"{objective} {metric}, {sampler} seed {sampler_seed}, on {where}")
        progress = TuneProgress(trials, 0, enabled=not quiet, tty=sys.stderr.isatty())
        progress.done = _done_before(data, name)
        try:
            res = run_tune(setup, data, n_trials=trials, jobs=jobs, dask=dask, sampler=sampler,
                           sampler_seed=sampler_seed, on_event=progress)
        finally:
            progress.close()
        for w in res.warnings:
            typer.echo(f"warning: {w}", err=True)
        best = res.best
        frag = None
        if output is not None and best is not None:
            frag = write_fragment(setup, best, output, [
                f"smaexp tune --study {name}: best of {res.n_trials} trials, trial {best['number']}",
                f"{objective} {metric} = {best['value']:.6g} over {setup.runs_per_trial} runs of {spec}",
                "include it at a spec's top level (include: FILE); the spec's own keys win, so leave these out"])
        if output is not None and best is None:
            typer.echo(f"no fragment written to {output}: no trial completed", err=True)
        if as_json:
            typer.echo(_dumps({"study": name, "best_params": best["params"] if best else {},
                               "best_value": best["value"] if best else None, "n_trials": res.n_trials,
                               "n_new": res.n_new, "objective": objective, "metric": metric,
                               "best_trial": best["number"] if best else None,
                               "runs": res.runs, "interrupted": res.interrupted,
                               "storage": str(res.study_dir / "journal.log"),
                               "fragment": str(frag) if frag else None}))
        else:
            failed = sum(1 for r in res.trials if r["state"] == "FAIL" and not r["interrupted"])
            typer.echo(f"trials   {res.n_trials} in the study ({failed} failed), {res.n_new} new; runs "
                       f"{res.runs['ran']} ran, {res.runs['reused']} reused in {res.wall_s:.1f} s")
            keys = [p.name for p in setup.params]
            if best is not None:
                typer.echo(f"best     trial {best['number']}: {objective} {metric} {best['value']:.4g}  "
                           + " ".join(f"{k}={fmt(best['params'][k])}" for k in keys))
                done = sorted((r for r in res.trials if r["state"] == "COMPLETE"),
                              key=lambda r: (r["value"], r["number"]))[:top]
                typer.echo(_table(done, keys, reasons=False))
            typer.echo(f"study    {res.study_dir / 'journal.log'}  (optuna-dashboard opens it)")
            if frag:
                typer.echo(f"fragment {frag}")
        if res.interrupted:
            typer.echo(f"interrupted by {res.interrupted}: the finished trials are kept; the same "
                       f"command resumes", err=True)
            raise typer.Exit(128 + _signal_number(res.interrupted))
        if best is None:
            typer.echo("no trial completed (see their reasons: smaexp tune --show "
                       f"{name})", err=True)
            raise typer.Exit(1)


def _done_before(data: Path, name: str) -> int:
    """Trials of the study that already count (for the progress bar)."""
    from ..tune.setup import study_dir

    try:
        if not (study_dir(data, name) / "journal.log").exists():
            return 0
        from ..tune import study_history
        _, records = study_history(data, name)
    except UsageError:
        return 0
    return sum(1 for r in records if r["state"] in ("COMPLETE", "FAIL") and not r["interrupted"])
