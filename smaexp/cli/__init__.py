"""The ``smaexp`` command line: thin; parse, call, print. One module per command group."""

from __future__ import annotations

import typer

from ..errors import SmaexpError
from . import data as _data
from . import runs as _runs
from . import view as _view

app = typer.Typer(name="smaexp", no_args_is_help=True, add_completion=False,
                  help="Run, record, model and compare control experiments on SMA wire actuators.",
                  pretty_exceptions_enable=False)

_runs.register(app)
_data.register(app)
_view.register(app)
from . import report as _report; _report.register(app)  # noqa: E402,E702 - report


def _print_error(err: SmaexpError) -> None:
    lines = err.lines() if hasattr(err, "lines") else [str(err)]
    for line in lines:
        typer.echo(f"error: {line}", err=True)


def main(argv: list[str] | None = None) -> int:
    """Console entry point: user errors become one line each and exit code 2."""
    try:
        app(args=argv, prog_name="smaexp", standalone_mode=False)
    except SmaexpError as err:
        _print_error(err)
        return 2
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    except (typer.Exit, SystemExit) as e:
        code = getattr(e, "exit_code", None)
        if code is None:
            code = getattr(e, "code", 0)
        return code or 0
    except Exception as e:  # click usage errors
        import click
        if isinstance(e, click.exceptions.ClickException):
            e.show()
            return e.exit_code
        if isinstance(e, click.exceptions.Abort):
            typer.echo("aborted", err=True)
            return 130
        raise
    return 0
