"""``smaexp import`` and ``smaexp fit``: recorded runs into the store, models out of runs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

DataOpt = Annotated[Path, typer.Option("--data", help="data root (runs are in DATA/runs/<run_id>)")]
MapOpt = Annotated[Optional[list[str]], typer.Option(
    "--map", help="canonical=column in the file, comma-separated or repeated (t=time,displacement=pos)")]
UnitOpt = Annotated[Optional[list[str]], typer.Option(
    "--unit", help="canonical=unit of the file's column (displacement=m, temperature=K, t=ms, voltage=mV)")]


def _fmt(x, unit: str = "") -> str:
    if x is None:
        return "n/a"
    return f"{x:.4g}" + (f" {unit}" if unit else "")


def _stats_line(label: str, s, unit: str) -> str:
    ign = f", {s.n_ignored} non-finite left out" if s.n_ignored else ""
    return (f"{label:<9} {s.source}  rms {_fmt(s.rms, unit)}  max {_fmt(s.max, unit)}  "
            f"relative {_fmt(s.relative)}  (n={s.n}{ign})")


def register(app: typer.Typer) -> None:
    @app.command("import")
    def import_(file: Annotated[Path, typer.Argument(help="recorded run: .csv/.tsv/.txt, .parquet, .mat")],
                map_: MapOpt = None,
                unit: UnitOpt = None,
                name: Annotated[Optional[str], typer.Option("--name", help="run name (default: the file's stem)")] = None,
                data: DataOpt = Path("data")) -> None:
        """Import a recorded hardware run as a dataset in DATA/runs/<run_id>/.

        Canonical columns: t (s), displacement (mm), temperature (degC), voltage (V), and
        optionally reference and current (A). Values are converted to those units; time is
        shifted to start at 0 and must be strictly increasing; NaN cells are kept and counted.
        """
        from ..importer import import_recording

        run_id, run_dir, meta = import_recording(file, data, column_map=map_, units=unit, name=name)
        typer.echo(f"run      {run_id}  (imported)")
        typer.echo(f"dataset  {run_dir / 'signals.parquet'}  ({meta['n_samples']} samples, "
                   f"{_fmt(meta['duration_s'], 's')}, step {_fmt(meta['dt_s'], 's')})")
        for canon, src in meta["column_map"].items():
            conv = meta["unit_conversions"][canon]
            typer.echo(f"column   {canon:<12} <- {src}  [{conv['source']} -> {conv['stored']}]")
        if meta["ignored_columns"]:
            typer.echo("ignored  " + ", ".join(meta["ignored_columns"]))
        if meta["nan_rows"]:
            per = ", ".join(f"{c} {n}" for c, n in meta["nan_per_column"].items() if n)
            typer.echo(f"nan      {meta['nan_rows']} rows with a NaN ({per})")

    @app.command()
    def fit(source: Annotated[str, typer.Argument(metavar="RUN_OR_FILE",
                                                  help="a run (id, unique prefix/suffix, folder, or name: NAME = its newest completed run, NAME@STATUS, NAME~N) or a data file")],
            model: Annotated[str, typer.Option("--model", help="kp | glomap")],
            input_: Annotated[str, typer.Option("--input", help="input column (e.g. displacement)")],
            output: Annotated[str, typer.Option("--output", help="output column (e.g. temperature)")],
            set_: Annotated[Optional[list[str]], typer.Option(
                "--set", help="hyperparameter or fit option name=value (K=16, input_range=0,1.8, a=0.2, "
                              "bounds=nonnegative|eq29, ridge=1e-6, gamma=10, gain=10, ...)")] = None,
            online: Annotated[bool, typer.Option("--online", help="run the adaptive law over the recording "
                                                                  "instead of least squares")] = False,
            validate: Annotated[Optional[list[str]], typer.Option(
                "--validate", help="another run (as RUN_OR_FILE) or data file to report the error on (repeatable)")] = None,
            out: Annotated[Optional[Path], typer.Option(
                "-o", "--out", help="model file (default: RUN/models/<kind>-<in>-to-<out>-<method>.json)")] = None,
            data: DataOpt = Path("data"),
            map_: MapOpt = None,
            unit: UnitOpt = None) -> None:
        """Fit a KP or GLO-MAP model from one column of a dataset to another and save it.

        Prints the RMS, max and relative error (RMS error / RMS of the output's deviation from
        its mean) on the training data and on each --validate dataset. --map/--unit apply to
        data files (read on the fly, not stored).
        """
        from .. import fitting

        train = fitting.load_dataset(source, data, column_map=map_, units=unit)
        vals = [fitting.load_dataset(v, data, column_map=map_ if Path(v).is_file() else None,
                                     units=unit if Path(v).is_file() else None)
                for v in (validate or [])]
        res = fitting.fit_model(train, model=model, input=input_, output=output,
                                settings=fitting.parse_settings(set_), online=online, validate=vals)
        hyper = " ".join(f"{k}={_short(v)}" for k, v in res.hyperparameters().items())
        opts = ", ".join(f"{k} {_short(v)}" for k, v in res.settings.items()
                         if k not in res.hyperparameters())
        typer.echo(f"model     {res.kind}  {hyper}")
        typer.echo(f"method    {res.provenance()['method']}" + (f"; {opts}" if opts else ""))
        typer.echo(f"fit       {res.input} [{res.input_unit}] -> {res.output} [{res.output_unit}]")
        typer.echo(_stats_line("train", res.train, res.output_unit))
        if res.adaptive is not None:
            typer.echo(_stats_line("adaptive", res.adaptive, res.output_unit))
        for s in res.validation:
            typer.echo(_stats_line("validate", s, res.output_unit))
        path = fitting.save_fit(res, out)
        typer.echo(f"saved     {path}")


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    return str(v)
