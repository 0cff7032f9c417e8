"""Which runs a report reads: stored runs reused by spec hash and seed, the missing ones run
(one at a time, or on a local process pool with ``jobs`` > 1), run ids given by name.

``resolve_runs`` turns command-line items into :class:`~smaexp.analysis.base.RunRef` s;
the reuse rule is :func:`smaexp.store.catalog.find_matching_run` (also the sweep's).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from ..errors import DataFileError, UsageError
from ..store.catalog import find_matching_run
from .suite import RunRef, Suite, SuiteEntry, load_suite
from .testsets import load_once, loading_once, seeds_of

__all__ = ["find_matching_run", "resolve_runs"]


def resolve_runs(items: Sequence[str], data_root: str | os.PathLike, **kw) -> tuple[list[RunRef], Suite | None]:
    """See :func:`_resolve_runs`; every spec is read once while the runs are resolved."""
    with loading_once():
        return _resolve_runs(items, data_root, **kw)


def _resolve_runs(items: Sequence[str], data_root: str | os.PathLike, *, overrides: Sequence[str] = (),
                 fresh: bool = False, on_event: Callable[[str, str, str, int, int], None] | None = None,
                 jobs: int = 1, seeds: int | None = None) -> tuple[list[RunRef], Suite | None]:
    """Turn command-line items (suite files, spec files, run ids) into runs, running what is missing.

    A ``.yaml``/``.yml`` item that exists is a suite (or a spec); anything else is a run id
    (see :func:`smaexp.store.names.find_run`). A suite's sensitivity map (``sensitivity:``) adds
    its runs after the suite's own (``RunRef.group == "sensitivity"``). ``overrides``
    (``key=value``) apply to every spec of a suite after the entry's own. ``on_event(kind,
    name, run_id)`` is told of each run as it is ``reused``, ``running`` (before it starts),
    ``ran`` or ``given``. ``fresh=True`` runs every suite spec anew (no reuse; e.g. after the
    plant's code changed, which the spec hash does not capture). ``jobs`` > 1 runs what is
    missing on that many processes (:class:`smaexp.sweep.pool.LocalPool`, as ``smaexp sweep
    -j``). Returns the runs, in the suite's order, and the first suite (whose metrics window
    the report uses), or None.

    Each tracking entry of a suite with ``seeds:`` runs once per seed (``seeds`` replaces the
    suite's count: ``smaexp report --seeds N``); its runs share ``RunRef.column`` and all but
    the first are ``replica``.
    """
    from ..store import provenance, catalog as store
    from ..store.names import find_run
    from ..spec import load_spec

    refs: list[RunRef | None] = []
    todo: list[tuple[int, SuiteEntry, Any]] = []   # (index in refs, entry, loaded spec)
    same: dict[tuple[str, int], int] = {}          # (spec hash, seed) -> its first todo item
    later: list[tuple[int, SuiteEntry, int]] = []  # (index in refs, entry, that todo item)
    first_suite: Suite | None = None
    emit = on_event or (lambda *a: None)
    tell = lambda kind, name, run_id: emit(kind, name, run_id, 0, 0)  # noqa: E731
    catalog = None if fresh else store.list_runs(data_root)  # read once
    column = 0
    told: list[tuple[str, str, str]] = []     # reused and given runs: told once the suites are read
    for item in items:
        p = Path(item)
        if p.suffix.lower() in (".yaml", ".yml") and p.exists():
            suite = load_suite(p, seeds=seeds)
            first_suite = first_suite or suite
            entries = (list(suite.entries) + list(suite.generalization)
                       + (list(suite.sensitivity.entries) if suite.sensitivity else []))
            for entry in entries:
                base = load_once(entry.spec, tuple(entry.overrides) + tuple(overrides))
                for n, seed in enumerate(seeds_of(base.spec.seed, entry.seeds)):
                    loaded = base if seed == base.spec.seed else with_seed(base, seed)
                    where = (column, seed, n > 0)
                    key = (provenance.spec_hash(loaded), loaded.spec.seed)
                    found = None if fresh else find_matching_run(data_root, key[0], key[1], catalog)
                    if found is not None:
                        refs.append(_ref(found.name, found, "reused", entry, where))
                        told.append(("reused", loaded.spec.name, found.name))
                    elif key in same:   # the same experiment twice (a sensitivity cell at the suite's
                        later.append((len(refs), entry, same[key], where))  # own reference): run it once
                        refs.append(None)
                    else:
                        same[key] = len(todo)
                        todo.append((len(refs), entry, loaded, where))
                        refs.append(None)
                column += 1
        elif p.suffix.lower() in (".yaml", ".yml") and not (p.is_dir() and (p / store.META).exists()):
            raise UsageError(f"suite or spec file not found: {item}")
        else:
            d = find_run(data_root, item)
            refs.append(RunRef(d.name, d, "given", column=column))
            told.append(("given", item, d.name))
            column += 1
    if not refs:
        raise UsageError("nothing to report: give a suite file, spec files or run ids")
    n_reused = sum(ev[0] == "reused" for ev in told)
    k_reused = 0
    for kind, name, run_id in told:
        if kind == "reused":
            k_reused += 1
            emit(kind, name, run_id, k_reused, n_reused)   # k of n: a caller may print only the count
        else:
            tell(kind, name, run_id)
    ran = _run_missing([(i, e, loaded) for i, e, loaded, _ in todo], data_root, jobs, _Counted(emit, len(todo)))
    for (i, entry, out_dir), (_, _, _, where) in zip(ran, todo):
        refs[i] = _ref(out_dir.name, out_dir, "ran", entry, where)
    for i, entry, k, where in later:
        out_dir = ran[k][2]
        refs[i] = _ref(out_dir.name, out_dir, "reused", entry, where)
    return [r for r in refs if r is not None], first_suite


class _Counted:
    """``tell(kind, name, run_id)`` for the runs a report makes, with ``k`` of ``n``: runs
    started (``running``) or finished (``ran``) so far, of the ``n`` to make."""

    def __init__(self, emit: Callable[[str, str, str, int, int], None], n: int):
        self.emit, self.n = emit, n
        self.counts = {"running": 0, "ran": 0}

    def __call__(self, kind: str, name: str, run_id: str) -> None:
        self.counts[kind] = self.counts.get(kind, 0) + 1
        self.emit(kind, name, run_id, self.counts[kind], self.n)


def with_seed(loaded, seed: int):
    """``loaded`` as ``load_spec`` gives it with ``seed=SEED`` appended to its overrides (the
    same spec, raw data, overrides and hash), without reading and validating the spec again."""
    from dataclasses import replace as _replace

    return _replace(loaded, spec=loaded.spec.model_copy(update={"seed": int(seed)}),
                    raw={**loaded.raw, "seed": int(seed)}, overrides=list(loaded.overrides) + [f"seed={seed}"])


def _ref(run_id: str, run_dir: Path, source: str, entry: SuiteEntry, where=(None, None, False)) -> RunRef:
    cell = None if entry.cell is None else {"frequency_hz": entry.cell[0], "amplitude_mm": entry.cell[1]}
    column, seed, replica = where
    return RunRef(run_id, run_dir, source, entry.label, group=entry.group, cell=cell, seed=seed,
                  column=column, replica=replica, case=entry.case, spec_file=entry.spec)


def _failed(entry: SuiteEntry, run_id: Any, status: Any, reason: Any, run_dir) -> DataFileError:
    return DataFileError(f"run {run_id} of {entry.spec} ended {status} ({reason}); the report needs "
                         f"completed runs", file=str(run_dir or entry.spec))


def _run_missing(todo, data_root, jobs: int, tell):
    """Run the missing entries: ``(index, entry, run folder)`` for each, in ``todo``'s order.
    Any run that does not complete stops the report with its reason (after the others)."""
    from ..store import catalog as store
    from ..run.session import execute

    if not todo:
        return []
    if jobs <= 1 or len(todo) == 1:
        out = []
        for i, entry, loaded in todo:
            tell("running", loaded.spec.name, "")
            res = execute(loaded, data_root)
            if res.meta.get("status") != "completed":
                raise _failed(entry, res.run_id, res.meta.get("status"), res.meta.get("reason"), res.run_dir)
            tell("ran", loaded.spec.name, res.run_id)
            out.append((i, entry, res.run_dir))
        return out
    from ..loop.runner import StopFlag, interrupts
    from ..sweep.pool import LocalPool

    @dataclass
    class _Task:
        index: int
        loaded: Any

    tasks = [_Task(k, loaded) for k, (_, _, loaded) in enumerate(todo)]
    rows: dict[int, dict] = {}

    def on_start(k: int) -> None:
        tell("running", todo[k][2].spec.name, "")

    def on_result(k: int, row: dict) -> None:
        rows[k] = row
        if row.get("status") == "completed":
            tell("ran", todo[k][2].spec.name, str(row.get("run_id")))

    flag = StopFlag()
    store.prepare_data_root(data_root)
    with interrupts(flag):
        LocalPool(jobs=jobs, data_root=str(data_root), skip_s=None).run(tasks, on_start, on_result, flag)
    out = []
    for k, (i, entry, _) in enumerate(todo):
        row = rows.get(k) or {}
        run_dir = store.runs_dir(data_root) / str(row["run_id"]) if row.get("run_id") else None
        if row.get("status") != "completed" or run_dir is None:
            raise _failed(entry, row.get("run_id"), row.get("status"), row.get("reason"), run_dir)
        out.append((i, entry, run_dir))
    return out
