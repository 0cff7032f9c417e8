"""``smaexp sweep``: a grid of overrides and seeds, run in parallel, tabled and summarised."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import UsageError
from .progress import StderrLine, bar, clock
from .runs import DataOpt, SetOpt, _signal_number


class SweepProgress(StderrLine):
    """Progress over runs on stderr: a redrawn bar on a terminal, else one line per run."""

    def __init__(self, total: int, enabled: bool, tty: bool):
        self.total, self.enabled, self.tty = total, enabled, tty
        self.done = self.ran = self.reused = self.bad = self.running = 0
        self.t0 = time.perf_counter()

    def __call__(self, kind: str, point, row: dict) -> None:
        if kind == "started":
            self.running += 1
        elif kind in ("reused", "finished"):
            self.done += 1
            self.reused += kind == "reused"
            if kind == "finished":
                self.running -= 1
                self.ran += 1
            self.bad += row.get("status") != "completed"
        if not self.enabled:
            return
        if self.tty:
            self._bar()
        elif kind == "finished":
            from ..sweep.metrics import score_text

            score = score_text(row)
            what = point.point.label
            self.line(f"[{self.done}/{self.total}] {row.get('status')}  {what}"
                      + (f"  {score}" if score else "")
                      + (f"  {row['run_id']}" if row.get("run_id") else ""))

    def _bar(self) -> None:
        el = time.perf_counter() - self.t0
        left = ""
        if self.ran and self.done < self.total:
            left = f", ~{clock(el / self.ran * (self.total - self.done))} left"
        self.redraw(f"{bar(self.done / self.total if self.total else 1.0)} {self.done}/{self.total} runs "
                    f"({self.ran} ran, {self.reused} reused, {self.bad} not completed, "
                    f"{self.running} in flight)  {clock(el)}{left}   ")


def _summary(df, metric: str, axes: list[str], top: int) -> str:
    import pandas as pd

    from ..analysis.base import fmt
    from ..sweep import sorted_rows

    from ..sweep.metrics import window_cell

    shown = sorted_rows(df, metric).head(top)
    cols = list(dict.fromkeys(axes + ["seed", "status", metric, "rms_error", "max_error", "window", "run_id"]
                              + ([] if metric in shown.columns else ["metrics_note"])))
    cols = [c for c in cols if c in shown.columns or (c == "window" and "rms_error" in shown.columns)]
    unit = next((u for u in df.get("unit", []) if isinstance(u, str) and u and u != "1"), "")
    head = [f"{c} ({unit})" if unit and c.endswith("_error") else c for c in cols]

    def cell(r, c):
        if c == "window":
            return window_cell({k: (None if _missing(v) else v) for k, v in r.items()})
        v = r[c]
        return v if isinstance(v, str) else fmt(None if pd.isna(v) else v)
    cells = [head] + [[cell(r, c) for c in cols] for _, r in shown.iterrows()]
    width = [max(len(str(row[i])) for row in cells) for i in range(len(cols))]
    return "\n".join("  " + "  ".join(str(v).ljust(w) for v, w in zip(row, width)).rstrip() for row in cells)


def _missing(v) -> bool:
    import pandas as pd
    try:
        return bool(pd.isna(v))
    except (TypeError, ValueError):
        return False


def register(app: typer.Typer) -> None:
    @app.command()
    def sweep(spec: Annotated[Path, typer.Argument(help="experiment spec (YAML)")],
              grid: Annotated[Optional[list[str]], typer.Option(
                  "--grid", help="KEY=V1,V2,... : one axis of the grid, values as --set reads them; "
                  "a list is [a,b], a comma inside a value is quoted ('a,b') (repeatable)")] = None,
              set_: SetOpt = None,
              seeds: Annotated[int, typer.Option("--seeds", min=1, help="seeds per point: the spec's "
                                                 "seed and the next N-1")] = 1,
              jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="local worker processes")] = 1,
              sort: Annotated[str, typer.Option("--sort", help="order the summary by this column "
                                                "(ascending; completed runs first)")] = "rms_error",
              top: Annotated[int, typer.Option("--top", min=1, help="rows of the summary")] = 10,
              skip: Annotated[Optional[float], typer.Option(
                  "--skip", help="error metrics over t >= S s only (recomputed from the datasets)")] = None,
              dask: Annotated[Optional[str], typer.Option(
                  "--dask", help="run on the Dask scheduler at ADDRESS (tcp://host:port), or "
                  "local:N for a LocalCluster of N workers")] = None,
              fresh: Annotated[bool, typer.Option("--fresh", help="run every point anew (reuse none)")] = False,
              data: DataOpt = Path("data"),
              quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress on stderr")] = False) -> None:
        """Run SPEC over the cartesian product of the --grid values and seeds, each point a run
        in DATA/runs; the table goes to DATA/sweeps/<sweep_id>/ (Parquet and CSV).

        A repeated sweep reuses completed runs (same spec hash and seed) and runs the rest.
        Exit code 0 when every point has a completed run, 1 when some did not complete (see
        their status in the table), 130 when interrupted."""
        from ..sweep import plan_sweep, run_sweep, sortable_columns

        if dask is None:  # the local workers read SMAEXP_EXECUTOR: a typo fails here, not in every run
            from ..compiled.planning import wanted
            wanted(None)
        plan = plan_sweep(spec, grid or [], fixed=set_ or [], n_seeds=seeds, data_root=data,
                          skip_s=skip, remote=dask is not None)
        if sort not in sortable_columns(plan):
            raise UsageError(f"unknown column '{sort}'; expected one of {', '.join(sortable_columns(plan))}",
                             key="--sort")
        sizes = " x ".join(str(len(a.texts)) for a in plan.axes) or "1"
        typer.echo(f"sweep    {plan.sweep_id}: {len(plan.points)} points ({sizes} x {len(plan.seeds or [0])} "
                   f"seed{'s' if len(plan.seeds or [0]) > 1 else ''}) on "
                   + (f"Dask {dask}" if dask else f"{jobs} local worker{'s' if jobs > 1 else ''}"))
        progress = SweepProgress(len(plan.points), enabled=not quiet, tty=sys.stderr.isatty())
        try:
            res = run_sweep(plan, data, jobs=jobs, dask=dask, fresh=fresh, on_event=progress)
        finally:
            progress.close()
        for w in res.warnings:
            typer.echo(f"warning: {w}", err=True)
        c = res.counts
        rate = f", {60 * c['ran'] / res.wall_s:.1f} runs/min" if c["ran"] and res.wall_s > 0 else ""
        typer.echo(f"runs     {c['ran']} ran, {c['reused']} reused, {c['not_completed']} not completed "
                   f"in {res.wall_s:.1f} s{rate}")
        typer.echo(f"table    {res.sweep_dir / 'table.parquet'}  (and table.csv)")
        unit = next((u for u in res.table.get("unit", []) if isinstance(u, str) and u), "")
        if sort in res.table.columns:
            typer.echo(f"best by {sort}{f' ({unit})' if unit and sort.endswith('_error') else ''}"
                       f"{f', after {skip:g} s' if skip else ''}:")
        else:
            typer.echo(f"points (no {sort} to sort by: see metrics_note):")
        typer.echo(_summary(res.table, sort, [a.name for a in plan.axes], top))
        if res.interrupted:
            typer.echo(f"interrupted by {res.interrupted}: {c['not_run']} points not run; the same "
                       f"command runs what is missing", err=True)
            raise typer.Exit(128 + _signal_number(res.interrupted))
        if c["not_completed"]:
            raise typer.Exit(1)
