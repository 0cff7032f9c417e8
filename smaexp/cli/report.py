"""``smaexp report``: the thesis's comparison tables, figures and HTML from a suite or runs."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Callable, Optional, Sequence

import typer

from ..metrics.windows import DEFAULT_WINDOW
from ..errors import UsageError
from .common import DataOpt


def make_report(items: Sequence[str], data_root: str | os.PathLike, out_dir: str | os.PathLike, *,
                overrides: Sequence[str] = (), fresh: bool = False, skip_s: float | None = None,
                step_skip_s: float | None = None, name: str | None = None, figures: bool = True,
                on_event: Callable[[str, str, str, int, int], None] | None = None, jobs: int = 1,
                seeds: int | None = None):
    """Resolve (and run what is missing), compute, draw and write the report folder.

    Writes ``report.md``, ``metrics.csv``, ``metrics.json``, ``report.html`` and the figure PNGs
    into ``out_dir``, each atomically. ``seeds``: score each tracking entry over this many seeds
    (the suite's ``seeds:`` otherwise). Returns ``(report, figure list, run refs)``.
    """
    from ..analysis import report as R
    from ..fileio import atomic_write, atomic_write_text

    if seeds is not None and seeds < 1:
        raise UsageError(f"--seeds must be a number >= 1, got {seeds!r}")
    refs, suite = R.resolve_runs(items, data_root, overrides=overrides, fresh=fresh,
                                 on_event=on_event, jobs=jobs, seeds=seeds)
    window = suite.window if suite is not None else DEFAULT_WINDOW
    for opt, key, v in (("--skip", "skip_s", skip_s), ("--step-skip", "step_skip_s", step_skip_s)):
        if v is not None:
            if not v >= 0:
                raise UsageError(f"{opt} must be a number of seconds >= 0, got {v!r}")
            window = replace(window, **{key: float(v)}, halve_short=False)
    from ..analysis.generalization import generalization_scores, generalization_summary
    from ..analysis.sensitivity import sensitivity_scores

    sens = sensitivity_scores(refs, window.skip_s)   # read a row group at a time, not loaded
    gen = generalization_scores(refs, window)
    main = [ref for ref in refs if not (ref.group or "").startswith("sensitivity") and ref.group != "generalization"]
    runs = [R.load_run(ref) for ref in main if not ref.replica]
    replicas: dict = {}
    for ref in main:
        if ref.replica:   # scored, then dropped: only the drawn run's signals stay in memory
            run = R.load_run(ref)
            replicas.setdefault(ref.column, []).append((run.meta.get("seed"), run.run_id, R.run_metrics(run, window)))
            del run
    extras = {"sensitivity": sens, "tuning": _tuning_of(main, overrides),
              "tuning_set": _tuning_set(suite)}
    if gen:
        extras["generalization"] = generalization_summary(gen)
        extras["generalization_scores"] = gen
    one_suite = suite is not None and len(items) == 1
    rep = R.compute_report(runs, window, name=name or (suite.name if one_suite else Path(out_dir).name),
                           extras=extras, replicas=replicas)
    figs = []
    if figures:
        from ..analysis.figures import Figure, report_figures
        from ..analysis.spread import spread_figure
        figs = report_figures(runs, window.skip_for)
        png = spread_figure(rep)
        if png is not None:
            figs.append(Figure("seed_spread.png", "Per-seed spread of the RMS tracking error",
                               "Every seed's RMS tracking error (dots), the median (bar) and its 95 % bootstrap "
                               "interval (line), per controller and test; log scale.", png, section="sinusoid"))
        if sens:
            from ..analysis.sensitivity import sensitivity_figure
            figs.append(Figure("sensitivity.png", "Sensitivity: RMS over frequency and amplitude",
                               "RMS tracking error of each controller (its own spec's gains) against the "
                               "sinusoid's frequency, one panel per amplitude; dashed: the fastest-cooling "
                               "bound.", sensitivity_figure(sens), section="sensitivity"))
    from ..analysis.html import render_html

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create the output folder {out} ({exc.strerror or exc})") from None
    for f in figs:
        atomic_write(out / f.name, lambda tmp, b=f.png: Path(tmp).write_bytes(b))
    atomic_write_text(out / "metrics.csv", R.metric_rows_csv(rep.rows))
    atomic_write_text(out / "metrics.json", R.metric_rows_json(rep))
    atomic_write_text(out / "report.md", R.render_markdown(rep, figs))
    atomic_write_text(out / "report.html", render_html(rep, figs))
    return rep, figs, refs


def _tuning_of(refs, overrides) -> dict:
    """label -> the ``smaexp tune`` fragments its spec includes (analysis.testsets.tuning_provenance)."""
    from ..analysis.testsets import tuning_provenance
    from ..errors import SmaexpError
    from ..spec import load_spec

    out: dict = {}
    for ref in refs:
        if ref.replica or ref.spec_file is None or not ref.label or ref.label in out:
            continue
        try:
            frags = tuning_provenance(load_spec(ref.spec_file))
        except SmaexpError:
            continue
        here = Path(ref.spec_file).parent
        out[ref.label] = [(os.path.relpath(f, here), head) for f, head in frags]
    return out


def _tuning_set(suite) -> dict | None:
    sets = getattr(suite, "test_sets", None)
    if sets is None or sets.tuning_references is None:
        return None
    from ..spec.reference_list import load_references
    base = suite.path.parent if suite.path is not None else Path(".")
    return {"references": os.path.relpath(sets.tuning_references, base),
            "n_references": len(load_references(sets.tuning_references)), "seeds": list(sets.tuning_seeds)}


def register(app: typer.Typer) -> None:
    @app.command()
    def report(items: Annotated[list[str], typer.Argument(
                   help="suite files, spec files or runs (a run id, folder or name: NAME, NAME@STATUS, "
                        "NAME~N as in `smaexp show`)", metavar="SUITE_OR_RUN")],
               out: Annotated[Optional[Path], typer.Option(
                   "--out", help="output folder (default reports/<suite name>)")] = None,
               data: DataOpt = Path("data"),
               set_: Annotated[Optional[list[str]], typer.Option(
                   "--set", metavar="KEY=VALUE", help="override every suite spec: key.path=value (repeatable; "
                   "a relative path is relative to the current folder)")] = None,
               skip: Annotated[Optional[float], typer.Option(
                   "--skip", metavar="SECONDS", help="metrics window of sinusoid, identification and other "
                   f"non-step runs: skip their first SECONDS (default: the suite file's metrics.skip_s, else "
                   f"{DEFAULT_WINDOW.skip_s:g}; the report states the window used)")] = None,
               step_skip: Annotated[Optional[float], typer.Option(
                   "--step-skip", metavar="SECONDS", help="the same for step runs (default: the suite "
                   f"file's metrics.step_skip_s, else {DEFAULT_WINDOW.step_skip_s:g})")] = None,
               fresh: Annotated[bool, typer.Option(
                   "--fresh", help="run every suite spec anew instead of reusing stored runs")] = False,
               no_figures: Annotated[bool, typer.Option("--no-figures", help="tables only")] = False,
               seeds: Annotated[Optional[int], typer.Option(
                   "--seeds", min=1, metavar="N", help="score each tracking entry over N seeds (the spec's "
                   "seed and the next N-1), replacing the suite's seeds: (a quick look: --seeds 2)")] = None,
               jobs: Annotated[int, typer.Option(
                   "-j", "--jobs", min=1, help="run what the suite lacks on this many processes "
                   "(default: the machine's cores, at most 8)")] = max(1, min(8, os.cpu_count() or 1))) -> None:
        """Compare controllers as in the thesis (Table 4, Fig. 32): run what the suite lacks
        (reusing stored runs of the same spec hash and seed), then write report.md, report.html,
        metrics.csv, metrics.json and the figures into the output folder."""
        def tell(kind: str, name: str, run_id: str, k: int = 0, n: int = 0) -> None:
            count = f"[{k}/{n}] " if n else ""
            if kind == "running":
                typer.echo(f"running  {count}{name}", err=True)
            elif kind == "ran":
                typer.echo(f"ran      {count}{run_id}", err=True)
            elif kind == "reused":  # one line for all of them (they are listed in metrics.json)
                if k == n:
                    typer.echo(f"reused   {n} stored run{'' if n == 1 else 's'} of the same spec hash and "
                               f"seed", err=True)
            else:
                typer.echo(f"{kind:<8} {run_id}", err=True)

        target = out
        if target is None:
            first = Path(items[0]) if items else Path("report")
            target = Path("reports") / (first.stem if first.suffix in (".yaml", ".yml") else "report")
        rep, figs, refs = make_report(items, data, target, overrides=set_ or [], fresh=fresh, skip_s=skip,
                                      step_skip_s=step_skip, figures=not no_figures, on_event=tell,
                                      jobs=jobs, seeds=seeds)
        n_ran = sum(r.source == "ran" for r in refs)
        plural = (lambda n, w: f"{n} {w}{'' if n == 1 else 's'}")
        typer.echo(f"report   {target}  ({plural(len(refs), 'run')}, {n_ran} new; {plural(len(figs), 'figure')})")
        typer.echo(f"window   {rep.window.describe()}")
        from ..analysis.render import terminal_summary
        for line in terminal_summary(rep):
            typer.echo(line)
        for p in rep.problems:
            typer.echo(f"warning: {p}", err=True)
