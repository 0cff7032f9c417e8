"""One run from start to finish: build, open the run folder, loop, close, score, record.

Everything a user can get wrong is checked before the run folder exists (spec, files it names,
the data folder, viewers to reach), so a bad input never leaves a folder that looks like a run.
"""

from __future__ import annotations

import json
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .. import __version__
from ..build import Built, build
from ..errors import DataFileError, RunFilesError, SmaexpError
from ..spec import LoadedSpec
from ..store import provenance, catalog as store
from ..store.artifacts import WeightsWriter, has_artifacts, write_artifacts
from ..fileio import atomic_write_text, os_reason
from ..loop.realtime import OffloadedSink, pacer_for
from ..loop.runner import LoopResult, StopFlag, interrupts, run_loop
from .scoring import metric_columns, note_metrics, tracking_metrics


#: the data sink keeps copies of the metrics' columns up to this size (a 601 s run of an inverse
#: controller at 1 kHz, four columns: 19 MB), so that the metrics need not read the file back; a
#: longer run's are dropped at this size (what they held adds to its peak memory)
KEPT_BYTES = 20 * 2**20
#: blocks of the compiled loop (32768 rows, a 6 MB buffer each) that may wait for the writer thread
OFFLOAD_BLOCKS = 8
#: after a second signal, how long the writer thread may take to write the blocks it still has
SETTLE_S = 5.0


@dataclass
class RunOutcome:
    run_id: str
    run_dir: Path
    meta: dict
    result: LoopResult


def execute(loaded: LoadedSpec, data_root: str | os.PathLike, *, rerun: list[str] | None = None,
            on_block: Callable[[int, int], None] | None = None,
            built: Built | None = None, stop: StopFlag | None = None,
            on_note: Callable[[str], None] | None = None,
            on_wait: Callable[[], None] | None = None) -> RunOutcome:
    """Run ``loaded`` and store it under ``data_root``; see the module docstring.

    SIGINT/SIGTERM are caught from the start: before the run folder exists a signal raises
    ``KeyboardInterrupt`` (nothing is left behind); once it exists, the loop ends at its next
    step with 0 V and the run is ``aborted``. ``stop``: a flag the caller may set itself
    (``stop.set("SIGINT")``, e.g. from ``on_block`` or another thread) to end the run exactly
    as that signal would; a sweep worker stops its run this way (smaexp.sweep). ``on_note``:
    called with a line for the user before the run waits for something (numba's first
    compilation of the compiled loop, :mod:`smaexp.compiled.warmup`); the line is also in
    ``meta.json`` as ``executor_note``. ``on_wait``: called every tenth of a second while it
    waits (a sweep worker looks for the sweep's stop there: set ``stop`` and the run ends
    before it starts, as ``KeyboardInterrupt``).
    """
    loaded.data_root = Path(data_root)
    flag = stop if stop is not None else StopFlag()
    with interrupts(flag):
        return _execute(loaded, data_root, rerun, on_block, built, flag, on_note, on_wait)


def _execute(loaded, data_root, rerun, on_block, built, flag: StopFlag, on_note=None,
             on_wait=None) -> RunOutcome:
    spec = loaded.spec
    targets_spec = list(spec.outputs.rerun) + list(rerun or [])
    viewer = None
    if targets_spec:
        from ..viewer import stream_worker  # rerun is imported in its child process only
        # bad values and unreachable viewers are errors before anything starts
        stream_worker.preflight(stream_worker.parse_rerun_targets(targets_spec, Path(data_root) / "runs" / "new"))
        viewer = stream_worker.ProcessRerunSink([])
        viewer.start()  # its `import rerun` overlaps the build below and the loop
    run_dir = None
    provenance.start_git_state()  # its git processes run while the run is built
    try:
        built = built or build(loaded)
        pacer = pacer_for(built.plant, spec.dt)  # real-time plants: absolute deadlines, lateness
        planned = _plan_executor(loaded, built, pacer)
        note = _warm_loop(planned, on_note, flag, on_wait)  # may wait: before the folder exists
        store.prepare_data_root(data_root)
        if flag.signal is not None:
            raise KeyboardInterrupt(flag.signal)
        run_id, run_dir = store.new_run_dir(data_root, spec.name)
        if viewer is not None:
            viewer.targets = stream_worker.parse_rerun_targets(targets_spec, run_dir)
    except BaseException:
        if viewer is not None:
            viewer.discard()
        if run_dir is not None:
            _remove_empty(run_dir)
        _release_plant(built)
        raise

    atomic_write_text(run_dir / store.SPEC, loaded.resolved_yaml())
    inputs = provenance.referenced_files(loaded)
    meta: dict[str, Any] = {
        "run_id": run_id,
        "name": spec.name,
        "description": spec.description,
        "status": "running",
        "reason": None,
        "start_time": store.now_iso(),
        "end_time": None,
        "seed": spec.seed,
        "spec_file": str(loaded.path) if loaded.path else None,
        "spec_hash": provenance.spec_hash(loaded, inputs),
        "inputs": inputs,
        "overrides": loaded.overrides,
        "duration_s": spec.duration,
        "dt_s": spec.dt,
        "plant": spec.plant.kind,
        "controller": spec.controller.kind,
        "reference": spec.reference.kind,
        "tracks": built.tracks,
        "smaexp_version": __version__,
        "environment": provenance.environment(),
        "process": {"pid": os.getpid(), "host": socket.gethostname()},
        "heartbeat_unix": time.time(),
        "n_samples": 0,
        "columns": {c.name: {"unit": c.unit, "role": c.role, "description": c.description,
                             **({"dtype": c.dtype} if c.dtype != "float64" else {})}
                    for c in built.channels},
    }
    meta["safety"] = {"max_temperature_c": built.safety.max_temperature_c}
    if built.warnings:
        meta["warnings"] = list(built.warnings)
    meta.update(_plant_metadata(built.plant))  # a rig: its identity (and a PWM rig's supply_v)
    store.write_meta(run_dir, meta)

    weights = (WeightsWriter(built.controller, run_dir, run_id, durable=pacer is not None)
               if has_artifacts(built.controller) else None)

    last_beat = [time.monotonic()]

    def heartbeat(sink: store.ParquetSink) -> None:  # (in a worker thread when offloaded)
        # a simulated or replayed run's meta.json at most once per flush interval: the compiled
        # loop completes a part every few tens of milliseconds, and replacing meta.json waits
        # behind the dataset's own writeback (ext4 flushes a file renamed over another): 8-28 ms
        # of the writer thread each, measured, while the loop waited for it (a live rig's
        # parts, one per flush interval, each get theirs)
        now = time.monotonic()
        if sink.durable or now - last_beat[0] >= spec.outputs.flush_interval_s:
            last_beat[0] = now
            meta["heartbeat_unix"] = time.time()
            meta["n_samples"] = sink.rows_written
            store.write_meta(run_dir, meta, sync=sink.durable)
        if weights is not None:  # the weight records collected since the last flush
            weights.flush()

    def block_done(k: int, n: int) -> None:  # in the loop's thread, after every block
        if weights is not None:
            weights.collect()
        if on_block is not None:
            on_block(k, n)

    # a live rig's rows cannot be made again: every part is fsynced, and the dataset streamed
    # beside them; a simulation's or a replay's are made again from the spec, bit for bit:
    # written once, into the streamed dataset, whose row groups are its record (store.salvage)
    parquet = store.ParquetSink(run_dir, flush_interval_s=spec.outputs.flush_interval_s, on_flush=heartbeat,
                                durable=pacer is not None, stream_only=pacer is None, keep=metric_columns(meta),
                                keep_bytes=KEPT_BYTES, background_cleanup=True)
    parquet.open(run_id, built.channels, meta)
    if meta.get("supply_v") is not None:
        parquet.extra_metadata["smaexp.supply_v"] = str(meta["supply_v"])
    sinks: list[Any] = [parquet]
    if viewer is not None:
        viewer.open(run_id, built.channels, meta)
        sinks.append(viewer)
    attach = getattr(built.controller, "attach_viewer", None)
    if attach is not None and len(sinks) > 1:
        attach(sinks[1])

    result: LoopResult | None = None
    if planned.name == "compiled":  # numba and the loop's kernels only for a run that takes them
        from ..compiled.executor import executor_for
        executor = executor_for(planned, built.plant, built.controller, built.safety, flag, spec.dt, pacer)
    else:
        from ..loop.steps import PythonSteps
        executor = PythonSteps(built.plant, built.controller, built.safety, flag, spec.dt, pacer)
    meta["executor"] = planned.name
    if planned.why is not None:
        meta["executor_reason"] = planned.why
    if note is not None:  # the compiled loop's first compilation (run.warmup)
        meta["executor_note"] = note
    # the data sink in a worker thread: a live rig's loop never waits for the disk (no fsync in
    # the loop); the compiled loop (which runs without the GIL) writes the Parquet files on the
    # second core while it takes the next block's steps
    offload = None
    if pacer is not None:
        offload = OffloadedSink(parquet)
    elif meta["executor"] == "compiled":
        offload = OffloadedSink(parquet, max_pending=OFFLOAD_BLOCKS)
    try:
        result = run_loop(reference=built.reference, n_steps=spec.n_steps, dt=spec.dt,
                          plant=built.plant, controller=built.controller, safety=built.safety,
                          sinks=sinks if offload is None else [offload, *sinks[1:]],
                          seed=spec.seed, stop=flag, on_block=block_done,
                          pace=spec.outputs.pace if pacer is None else None, pacer=pacer,
                          executor=executor, block_rows=getattr(executor, "block_rows", 1000))
        if offload is not None:
            result = offload.finish(result)
        meta.update(_plant_metadata(built.plant))
        if pacer is not None:  # the pacer's timing, and a rig link's error counts
            meta["realtime"] = {**pacer.summary(), **_plant_realtime(built.plant)}
        _close(run_dir, meta, built, sinks, result, weights, skip_compact=flag.count >= 2)
    except KeyboardInterrupt:
        # a second signal during cleanup: keep what is on disk (parts stay readable), say so;
        # the blocks the writer still has and its unfinished part go to disk first (milliseconds:
        # the merge is what is skipped), so that every row made is in a part, and counted
        if offload is None or offload.settle(SETTLE_S):  # the sinks are this thread's alone now
            _keep_parts(parquet, weights)
        # (else the writer is stuck on the disk: the sinks are left to it, the repair tidies up)
        parquet_rows = parquet.rows_written
        first = (result.reason if result is not None and result.reason
                 else f"interrupted by {flag.signal or 'SIGINT'}")  # (a completed loop has none)
        meta.update(status="aborted", end_time=store.now_iso(), n_samples=parquet_rows,
                    interrupt=(result.interrupt if result else None) or flag.signal,
                    reason=first + "; cleanup skipped by a second signal")
        store.write_meta(run_dir, meta)
        result = result or LoopResult("aborted", meta["reason"], parquet_rows, 0.0)
    except OSError as exc:  # the disk filled or failed while closing: say so in the meta if we can
        reason = f"could not write the run's files: {os_reason(exc)}"
        _keep_parts(parquet, weights)
        meta.update(status="failed", end_time=store.now_iso(), n_samples=parquet.rows_written,
                    reason=(result.reason + "; " if result and result.reason else "") + reason)
        try:
            store.write_meta(run_dir, meta)
        except OSError:
            raise RunFilesError(f"{reason}; the {parquet.rows_written} rows on disk are kept, but "
                                f"meta.json could not be updated either (the run is listed as "
                                f"incomplete): free space, then `smaexp runs --repair` closes it",
                                file=str(run_dir)) from None
        result = LoopResult("failed", meta["reason"], result.n_steps if result else 0,
                            result.wall_s if result else 0.0)
    return RunOutcome(run_id=run_id, run_dir=run_dir, meta=meta, result=result)


def _keep_parts(parquet, weights) -> None:
    """A close cut short (a second signal, a failing disk): the rows the sink holds into a part,
    if the disk takes them now, and the streamed files dropped: the parts are the run's record
    (``smaexp runs --repair`` merges them)."""
    try:
        parquet.flush()
    except OSError:
        pass
    parquet.discard_stream()
    if weights is not None:
        weights.discard_stream()


def _close(run_dir: Path, meta: dict, built: Built, sinks: list, result: LoopResult,
           weights: WeightsWriter | None, skip_compact: bool) -> None:
    problems: list[str] = []
    for s in sinks[1:]:  # display sinks fail softly
        try:
            s.close(result.status)
        except Exception as exc:  # noqa: BLE001 - recorded, never fatal
            problems.append(f"{type(s).__name__}: {exc}")
        problems.extend(getattr(s, "problems", []))
    parquet = sinks[0]
    if result.trip:
        parquet.extra_metadata["smaexp.trip"] = json.dumps(result.trip)
    if skip_compact:  # parts left as they are (a second signal): `smaexp runs --repair` merges them
        parquet.flush()
        parquet.discard_stream()
        if weights is not None:
            weights.discard_stream()
        n_samples = store.signals_rows(run_dir)
    else:
        n_samples = parquet.close(result.status)
    artifacts = {}
    kept = parquet.kept if not skip_compact else None  # copies of every row received, or None
    if kept is not None and any(len(c) != n_samples for c in kept.values()):
        kept = None  # rows that did not reach the dataset (a full disk): the metrics read the file
    try:  # after the dataset: the models' fit errors are read from it (or from the kept columns)
        if weights is not None and result.status != "failed":
            artifacts = write_artifacts(built.controller, run_dir=run_dir, run_id=meta["run_id"],
                                        weights=weights, columns=kept)
        elif weights is not None and not skip_compact:  # a failed run keeps the weights it recorded
            artifacts = {"weights": weights.close()}
    except SmaexpError:
        raise
    except Exception as exc:  # noqa: BLE001
        problems.append(f"saving the controller's model failed: {exc}")
    meta.update({
        "status": result.status,
        "reason": result.reason,
        "end_time": store.now_iso(),
        "n_samples": n_samples,
        "trip": result.trip,
        "interrupt": result.interrupt,
        "loop": {"wall_s": round(result.wall_s, 6), "steps": result.n_steps,
                 "steps_per_s": round(result.n_steps / result.wall_s, 1) if result.wall_s > 0 else None,
                 "real_time_factor": round(result.real_time_factor, 2) if result.wall_s > 0 else None,
                 "voltage_clamped_steps": getattr(built.safety, "clamped", 0)},
        "streaming": {"problems": problems} if problems or len(sinks) > 1 else None,
        "artifacts": artifacts or None,
        "heartbeat_unix": time.time(),
    })
    meta["metrics"] = tracking_metrics(run_dir if kept is None else kept, meta, built.reference_unit,
                                       adapting=getattr(built.controller, "adapt", None))
    note_metrics(meta)
    parquet.wait()  # the parts' removal, begun at its close
    store.write_meta(run_dir, meta)


def _plan_executor(loaded: LoadedSpec, built: Built, pacer):
    """Who takes the steps (:func:`smaexp.compiled.planning.plan`). ``outputs.executor: compiled``
    (or ``SMAEXP_EXECUTOR=compiled``) on a run the compiled loop does not cover: an error naming
    the key, before the run folder exists."""
    from ..compiled.planning import plan
    try:
        return plan(built.plant, built.controller, built.safety, pacer=pacer,
                    want=loaded.spec.outputs.executor, n_steps=loaded.spec.n_steps)
    except SmaexpError:  # a bad SMAEXP_EXECUTOR (UsageError)
        raise
    except ValueError as exc:
        raise loaded.error(str(exc), ("outputs", "executor")) from None


def _warm_loop(planned, say, flag: StopFlag, on_wait=None) -> str | None:
    """numba's first compilation of the compiled loop (:func:`smaexp.compiled.warmup.prepare`); a
    signal (or ``on_wait`` setting ``flag``) ends the wait, and the caller then ends the run
    before its folder exists."""
    from ..compiled.warmup import prepare

    def cancelled() -> bool:
        if on_wait is not None and flag.signal is None:
            on_wait()
        return flag.signal is not None

    return prepare(planned, say=say, cancelled=cancelled)


def _plant_metadata(plant) -> dict[str, Any]:
    get = getattr(plant, "run_metadata", None)
    return dict(get()) if get is not None else {}


def _plant_realtime(plant) -> dict[str, Any]:
    get = getattr(plant, "realtime_metadata", None)
    return dict(get()) if get is not None else {}


def _release_plant(built) -> None:
    """A run that never started: let hardware go (a rig's port; its drive is still 0)."""
    close = getattr(getattr(built, "plant", None), "close", None)
    if close is not None:
        try:
            close()
        except Exception:  # noqa: BLE001 - the run is failing for another reason
            pass


def _remove_empty(run_dir: Path) -> None:
    try:
        run_dir.rmdir()
    except OSError:
        pass
