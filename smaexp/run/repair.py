"""``smaexp runs --repair``: close a run whose process left its rows in parts (see :func:`repair`).

It merges and scores the run as the session's own close would (:mod:`smaexp.run.scoring`), so it
lives with the run, not in the run store (which would then import the session back).
"""

from __future__ import annotations

import shutil
from pathlib import Path
import os
from typing import Any

from ..errors import DataFileError, SmaexpError
from ..fileio import os_reason
from ..store.artifacts import WEIGHTS_FILE, WEIGHTS_PARTS
from ..store.catalog import (PARTS, PARTS_DONE, SIGNALS, SPEC, compact, effective_status, list_runs, now_iso,
                             read_meta, signals_rows, write_meta)
from .scoring import note_metrics, tracking_metrics


def repair(run_dir: Path) -> dict[str, Any]:
    """Close a run that left its rows in parts: merge them into ``signals.parquet``, score it.

    A run whose process died (``incomplete``) becomes ``aborted`` with a reason saying so and how
    many samples were recovered (its metrics cover those); an ``aborted`` or ``failed`` run (a
    second Ctrl-C, a full disk) keeps its status and reason. Either way the metrics are computed
    from the merged dataset, as a run's own close would, and ``repaired_time`` is set. Returns
    the new meta."""
    run_dir = Path(run_dir)
    meta = read_meta(run_dir)
    status = effective_status(meta)
    if status in ("running", "completed") or not _has_parts(run_dir):
        raise SmaexpError(f"run is {status} with no parts to merge: nothing to repair", file=str(run_dir))
    new_status = "aborted" if status == "incomplete" else status
    for name in (SIGNALS, WEIGHTS_FILE):  # a streamed file without its footer
        for stale in run_dir.glob(f".{name}.*.tmp"):
            stale.unlink(missing_ok=True)
    shutil.rmtree(run_dir / PARTS_DONE, ignore_errors=True)  # parts of a dataset closed already
    compact(run_dir, {"smaexp.status": new_status})
    # an adaptive controller's weights, if any
    compact(run_dir, parts_dir=WEIGHTS_PARTS, target=WEIGHTS_FILE)
    try:
        n = signals_rows(run_dir)
    except DataFileError:
        n = 0
    note = (f"the run's process ended without closing the run (killed, crashed, or its disk full); "
            f"repaired by `smaexp runs --repair`: {n} samples recovered, metrics over those")
    if status == "incomplete":
        meta["reason"] = f"{meta['reason']}; {note}" if meta.get("reason") else note
    meta.update(status=new_status, n_samples=n, repaired_time=now_iso(),
                end_time=meta.get("end_time") or now_iso())
    if n:
        unit = ((meta.get("columns") or {}).get("reference") or {}).get("unit", "")
        meta["metrics"] = tracking_metrics(run_dir, meta, unit)
    note_metrics(meta)
    write_meta(run_dir, meta)
    return meta


def _has_parts(run_dir: Path) -> bool:
    """Parts of the dataset, or of the weights (a repair that failed after merging the dataset,
    a full disk, left those)."""
    return (run_dir / PARTS).is_dir() or (run_dir / WEIGHTS_PARTS).is_dir()


#: how :func:`repair_all` starts the line of a run it cannot repair
CANNOT_REPAIR = "cannot repair "


def repair_all(data_root: str | os.PathLike) -> list[str]:
    """``smaexp runs --repair``: :func:`repair` every run that left parts behind; one line per
    run saying what was done, or why it cannot be (a broken meta.json), or that nothing needed it."""
    lines = []
    for r in list_runs(data_root):
        d = Path(r["path"])
        if r["status"] == "broken":
            has = [n for n in (SIGNALS, PARTS, SPEC) if (d / n).exists()]
            kept = f"; its files ({', '.join(has)}) are left as they are" if has else "; the folder holds no rows"
            lines.append(f"{CANNOT_REPAIR}{r['run_id']}: {r['reason']}{kept}")
        elif r["status"] in ("incomplete", "aborted", "failed") and _has_parts(d):
            try:
                m = repair(d)
            except OSError as exc:  # (a DataFileError is an OSError: a part it cannot read)
                why = str(exc) if isinstance(exc, SmaexpError) else os_reason(exc)
                lines.append(f"{CANNOT_REPAIR}{r['run_id']}: {why}; what it did not merge is left as it "
                             f"is (nothing is lost: run the repair again once that is mended)")
                continue
            lines.append(f"repaired {r['run_id']}: {m['status']}, {m['n_samples']} samples")
    if not lines:
        lines.append("nothing to repair: no run left rows in parts or a broken meta.json")
    return lines
