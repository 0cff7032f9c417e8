"""``smaexp runs`` and ``smaexp show``: the stored runs, told apart (units, windows, overrides)."""

from __future__ import annotations

import datetime as dt
import fnmatch
import json
import operator
import re
from pathlib import Path
from typing import Annotated, Any, Mapping, Optional, Sequence

import typer

from ..errors import UsageError
from .common import RUN_HELP, DataOpt, fmt, headline, metric_unit, with_unit

_OPS = {"<=": operator.le, ">=": operator.ge, "!=": operator.ne, "==": operator.eq,
        "<": operator.lt, ">": operator.gt, "=": operator.eq}
_WHERE = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(<=|>=|!=|==|<|>|=)\s*(\S.*?)\s*$")
_REL = re.compile(r"^(\d+(?:\.\d+)?)\s*([smhdw])$")
_UNIT_S = {"s": 1, "m": 60, "h": 3600, "d": 86400, "w": 604800}


# ---------------------------------------------------------------------------- filters

def parse_where(expr: str):
    """``KEY OP VALUE`` (``rms_error<0.5``, ``model_rms_error>=2``, ``whole_run.rms_error<1``,
    ``seed=2``, ``controller=inverse_kp``): KEY is looked up in the run's metrics (dotted for
    nested), then in meta.json; numbers compare as numbers, anything else as text (= and !=).
    Returns ``predicate(run) -> bool``; a run without the key never matches."""
    m = _WHERE.match(expr)
    if not m:
        raise UsageError(f"'{expr}' is not KEY<VALUE, KEY>=VALUE, KEY=VALUE, ... (e.g. rms_error<0.5)",
                         key="--where")
    key, op, raw = m.group(1), m.group(2), m.group(3)
    fn = _OPS[op]
    try:
        want: Any = float(raw)
    except ValueError:
        if op not in ("=", "==", "!="):
            raise UsageError(f"'{expr}': {op} needs a number, got {raw!r}", key="--where") from None
        want = raw

    def pred(run: Mapping[str, Any]) -> bool:
        v = _lookup(run.get("metrics") or {}, key)
        if v is None:
            v = _lookup(run, key)
        if v is None:
            return False
        if isinstance(want, float):
            try:
                return bool(fn(float(v), want))
            except (TypeError, ValueError):
                return False
        return bool(fn(str(v), want))

    return pred


def _lookup(d: Mapping[str, Any], key: str) -> Any:
    cur: Any = d
    for part in key.split("."):
        if not isinstance(cur, Mapping) or part not in cur:
            return None
        cur = cur[part]
    return None if isinstance(cur, (Mapping, list)) else cur


def parse_since(text: str, now: dt.datetime | None = None) -> dt.datetime:
    """``30m``, ``2h``, ``3d``, ``1w`` ago, ``today``, ``yesterday``, or an ISO date or time
    (``2026-12-16``, ``2026-12-16T14:00``; local time unless it says its zone)."""
    now = now or dt.datetime.now().astimezone()
    t = text.strip().lower()
    m = _REL.match(t)
    if m:
        return now - dt.timedelta(seconds=float(m.group(1)) * _UNIT_S[m.group(2)])
    if t in ("today", "yesterday"):
        day = now.replace(hour=0, minute=0, second=0, microsecond=0)
        return day - dt.timedelta(days=1) if t == "yesterday" else day
    try:
        when = dt.datetime.fromisoformat(text.strip())
    except ValueError:
        raise UsageError(f"'{text}' is not a time: use 30m, 2h, 3d, 1w, today, yesterday, or an ISO "
                         f"date/time such as 2026-12-16 or 2026-12-16T14:00", key="--since") from None
    return when if when.tzinfo else when.astimezone()


def _started(run: Mapping[str, Any]) -> dt.datetime | None:
    try:
        t = dt.datetime.fromisoformat(str(run.get("start_time")))
    except ValueError:
        return None
    return t if t.tzinfo else t.astimezone()


def select(runs: Sequence[Mapping[str, Any]], *, name: str | None = None,
           status: Sequence[str] = (), since: str | None = None, where: Sequence[str] = (),
           last: int | None = None) -> list[Mapping[str, Any]]:
    """The runs that pass every filter, oldest first (``last``: only the newest N)."""
    preds = [parse_where(w) for w in where]
    statuses = {s.strip().lower() for item in status for s in item.split(",") if s.strip()}
    t0 = parse_since(since) if since else None
    out = []
    for r in runs:
        if name and not fnmatch.fnmatchcase(str(r.get("name") or ""), name):
            continue
        if statuses and str(r.get("status")) not in statuses:
            continue
        if t0 is not None:
            started = _started(r)
            if started is None or started < t0:
                continue
        if not all(p(r) for p in preds):
            continue
        out.append(r)
    if last is not None:
        out = out[-last:] if last > 0 else []
    return out


# ---------------------------------------------------------------------------- the table

def _window_cell(met: Mapping[str, Any]) -> str:
    w = met.get("window") or {}
    a, b = w.get("from_s"), w.get("to_s")
    return "" if a is None or b is None else f"{fmt(a)}-{fmt(b)} s"


def table_rows(runs: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """The ``smaexp runs`` table: a header and one row of cells per run (units in the cells)."""
    from ..metrics.windows import open_loop, test_kind

    header = ["run id", "status", "test", "controller", "samples", "rms error", "max error", "of",
              "window", "overrides"]
    rows = []
    for r in runs:
        met = r.get("metrics") or {}
        rms, mx, what = headline(met) if met else ("", "", "")
        if not met and open_loop(r) and r.get("status") != "broken":
            rms, mx, what = "-", "-", "open loop: none"
        rows.append([str(r.get("run_id")), str(r.get("status")), test_kind(r) if r.get("status") != "broken" else "",
                     str(r.get("controller") or r.get("kind") or "-"), str(r.get("n_samples", 0) or 0),
                     rms, mx, what, _window_cell(met),
                     " ".join(r.get("overrides") or []) or "-"])
    return header, rows


def render(header: list[str], rows: list[list[str]], right: set[int] = frozenset()) -> list[str]:
    widths = [max([len(h)] + [len(row[i]) for row in rows]) for i, h in enumerate(header)]

    def line(cells):
        return "  ".join((c.rjust(w) if i in right else c.ljust(w)) for i, (c, w) in
                         enumerate(zip(cells, widths))).rstrip()
    return [line(header)] + [line(r) for r in rows]


# ---------------------------------------------------------------------------- show

def show_lines(meta: Mapping[str, Any], run_dir: Path) -> list[str]:
    """``smaexp show``: identity, provenance, overrides, the metrics with units and window."""
    from ..metrics.windows import window_text

    out = []
    for key in ("run_id", "name", "status", "reason", "start_time", "end_time", "seed", "spec_file",
                "spec_hash", "plant", "controller", "reference", "n_samples"):
        if meta.get(key) not in (None, ""):
            out.append(f"{key:<12} {meta[key]}")
    out.append(f"{'overrides':<12} {' '.join(meta.get('overrides') or []) or 'none'}")
    for name, digest in (meta.get("inputs") or {}).items():
        out.append(f"{'input':<12} {name}  {str(digest)[:23]}")
    git = (meta.get("environment") or {}).get("git") or {}
    if git.get("commit"):
        out.append(f"{'git':<12} {git['commit'][:12]}{' (dirty)' if git.get('dirty') else ''}")
    if meta.get("trip"):
        out.append(f"{'trip':<12} {meta['trip']['reason']}")
    if meta.get("repaired_time"):
        out.append(f"{'repaired':<12} {meta['repaired_time']}")
    met = meta.get("metrics") or {}
    if not met and meta.get("metrics_note"):
        out.append(f"{'metrics':<12} none: {meta['metrics_note']}")
    if met:
        w = met.get("window") or {}
        out.append(f"metrics      over {window_text(w)}" + (f", the {w['test']} window" if w.get("test") else ""))
        if met.get("quantity"):
            out.append(f"  {'rms_error etc.':<24} {met['quantity']}")
        if met.get("model_quantity"):
            out.append(f"  {'model_* ':<24} {met['model_quantity']}")
        skip = {"window", "whole_run", "quantity", "model_quantity", "model_unit", "headline"}
        for k, v in met.items():
            if k in skip:
                continue
            out.append(f"  {k:<24} {with_unit(v, metric_unit(k, met))}")
        whole = met.get("whole_run") or {}
        if whole:
            span = (f", t = {fmt(whole['from_s'])}-{fmt(whole['to_s'])} s"
                    if whole.get("from_s") is not None and whole.get("to_s") is not None else "")
            out.append(f"  whole run (every sample{span}): " + ", ".join(
                f"{k} {with_unit(v, metric_unit(k, met))}" for k, v in whole.items()
                if k not in ("from_s", "to_s")))
    out.append("files")
    out += [f"  {f}" for f in sorted(Path(run_dir).iterdir())]
    return out


def register(app: typer.Typer) -> None:
    @app.command("runs")
    def runs_(data: DataOpt = Path("data"),
              name: Annotated[Optional[str], typer.Option(
                  "--name", help="only runs of this name (the spec's name:; * and ? as wildcards)")] = None,
              status: Annotated[Optional[list[str]], typer.Option(
                  "--status", metavar="STATUS", help="only runs with this status: completed, aborted, "
                  "failed, incomplete, running (repeatable or comma-separated)")] = None,
              since: Annotated[Optional[str], typer.Option(
                  "--since", metavar="WHEN", help="only runs started since: 30m, 2h, 3d, 1w, today, "
                  "yesterday, or an ISO date/time (2026-12-16, 2026-12-16T14:00)")] = None,
              where: Annotated[Optional[list[str]], typer.Option(
                  "--where", metavar="KEY<VALUE", help="only runs whose metric (or meta.json key) passes: "
                  "rms_error<0.5, model_rms_error>=2, whole_run.rms_error<1, seed=2 (repeatable: all must hold)")] = None,
              last: Annotated[Optional[int], typer.Option("--last", metavar="N", min=0,
                                                          help="only the newest N of those")] = None,
              as_json: Annotated[bool, typer.Option("--json", help="machine-readable output (every field of "
                                                    "meta.json that tells runs apart, metrics included)")] = False,
              repair: Annotated[bool, typer.Option("--repair", help="close incomplete runs (killed, crashed): "
                                                   "merge their parts into signals.parquet, score them, mark "
                                                   "them aborted with a note; exit code 1 if a run "
                                                   "cannot be repaired (the listing still follows)")] = False) -> None:
        """List the stored runs, oldest first: status, test kind, the run's error with its unit
        and window (rms/max of the tracking error; of the model error for identification runs),
        and the --set overrides it ran with."""
        from ..run.repair import CANNOT_REPAIR, repair_all
        from ..store.catalog import list_runs

        unrepaired = 0
        if repair:
            for line in repair_all(data):
                typer.echo(line, err=True)
                unrepaired += line.startswith(CANNOT_REPAIR)
        everything = list_runs(data)
        rows = select(everything, name=name, status=status or [], since=since, where=where or [], last=last)
        if as_json:
            keep = ("run_id", "name", "status", "reason", "start_time", "end_time", "seed", "controller",
                    "plant", "reference", "n_samples", "spec_hash", "spec_file", "overrides", "metrics",
                    "metrics_note", "path")
            typer.echo(json.dumps([{k: r.get(k) for k in keep} for r in rows], indent=2))
            if unrepaired:
                raise typer.Exit(1)
            return
        if not rows:
            typer.echo(f"no runs in {Path(data) / 'runs'}" if not everything else
                       f"no run of the {len(everything)} in {Path(data) / 'runs'} passes the filters")
            if unrepaired:
                raise typer.Exit(1)
            return
        header, cells = table_rows(rows)
        for line in render(header, cells, right={4, 5, 6}):
            typer.echo(line)
        for r in rows:
            if r["status"] == "broken":
                typer.echo(f"broken {r['run_id']}: {r.get('reason') or 'meta.json is unreadable'}")
        if unrepaired:
            raise typer.Exit(1)

    @app.command()
    def show(run: Annotated[str, typer.Argument(help=RUN_HELP, metavar="RUN")],
             data: DataOpt = Path("data"),
             as_json: Annotated[bool, typer.Option("--json", help="print meta.json as it is stored "
                                                   "(status made effective), for tools")] = False) -> None:
        """Show a run: identity, provenance, the overrides it ran with, its metrics (with units and
        the window they cover) and its files."""
        from ..store import catalog as store
        from ..store.names import find_run

        d = find_run(data, run)
        meta = store.read_meta(d)
        meta["status"] = store.effective_status(meta)
        if as_json:
            typer.echo(json.dumps(meta, indent=2))
            return
        for line in show_lines(meta, d):
            typer.echo(line)
