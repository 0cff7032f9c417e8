"""The ``smaexp`` command line: thin; parse, call, print. One module per command group.

Exit codes: 0 done; 1 a run failed (a component raised, the disk filled) or another error the
system caused; 2 a user error (spec, data file, model file, command line: one line each);
3 a run aborted by a safety trip; 128 + N a run interrupted by signal N (130 Ctrl-C, 143 SIGTERM).
"""

from __future__ import annotations

import gc
import importlib
import os
import sys
from typing import TYPE_CHECKING

from ..errors import SmaexpError
from .pipes import tolerate_closed_stdout

if TYPE_CHECKING:
    import typer

# typer (and the command modules, with numpy and pydantic) are imported in main(), after the
# collector's threshold is raised (see _start)

#: the command modules, in the order the root help lists their commands
MODULES = ("runs", "catalog", "data", "view", "report", "kinds", "rig", "sweep", "tune", "twin")
#: which module registers each command (tests/test_startup.py checks it against the modules): a
#: command line naming its command first builds only that module's commands, so ``smaexp run``
#: neither imports the other commands' modules nor has typer build their parameters (some 40 ms
#: of a short run's CPU); anything else (``--help``, ``--version``, a misspelt command) gets all
COMMANDS = {"run": "runs", "validate": "runs", "runs": "catalog", "show": "catalog",
            "import": "data", "fit": "data", "view": "view", "report": "report", "kinds": "kinds",
            "fake-rig": "rig", "sweep": "sweep", "tune": "tune", "identify-plant": "twin",
            "twin": "twin"}


def _version(value: bool) -> None:
    if value:
        import typer

        from .. import __version__
        typer.echo(f"smaexp {__version__}")
        raise typer.Exit()


def build_app(modules: tuple[str, ...] = MODULES) -> typer.Typer:
    """The ``smaexp`` app with the commands of ``modules`` (default: every command)."""
    import typer

    from .common import Group

    def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                           help="print the version and exit")) -> None:
        """Run, record, model and compare control experiments on SMA wire actuators."""

    new = typer.Typer(name="smaexp", no_args_is_help=True, add_completion=False, cls=Group,
                      help="Run, record, model and compare control experiments on SMA wire actuators.",
                      pretty_exceptions_enable=False)
    new.callback()(_root)
    for name in modules:
        importlib.import_module(f"{__name__}.{name}").register(new)
    return new


def _app_for(argv: list[str] | None) -> typer.Typer:
    args = sys.argv[1:] if argv is None else argv
    owner = COMMANDS.get(args[0]) if args else None
    return build_app((owner,)) if owner else __getattr__("app")


def __getattr__(name: str):
    # ``app``, the whole command line, is built on first use (``smaexp run`` does without it)
    if name == "app":
        globals()["app"] = built = build_app()
        return built
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _print_error(err: SmaexpError) -> None:
    import typer

    lines = err.lines() if hasattr(err, "lines") else [str(err)]
    for line in lines:
        typer.echo(f"error: {line}", err=True)


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit code (see the module docstring).

    The command line is parsed in click's standalone mode, so usage errors print click's
    usage message and exit 2; what a command raises comes here. A reader that closes stdout
    early (``smaexp ... | head``) does not change the exit code (:mod:`.pipes`).
    """
    # a command's start-up (typer's, pydantic's schemas, numba, pyarrow) allocates hundreds of
    # thousands of objects that live as long as the process: with the default threshold (700)
    # the collector walks them some 300 times, about a tenth of a short run's CPU; a larger
    # first generation collects the same garbage, later (this process only: not a library
    # setting; raised before typer is imported: its import alone costs some 60 collections)
    gc.set_threshold(50_000, 10, 10)
    # pydantic looks for plugins (observability hooks) in every installed distribution's entry
    # points when it builds the first validator: some 20 ms of each command's start-up for
    # none here. A user who sets the variable (to enable some) is left alone
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
    # OpenBLAS (numpy's BLAS) starts a thread per core at numpy's import, which then spins for
    # 2**28 cycles (about 0.1 s) waiting for work before it sleeps: 0.1 s of the other core's
    # CPU every process, for nothing (measured: `python -c "import numpy"` 272 -> 153 ms of
    # CPU, medians of 11; a 1 s PI run 730 -> 628 ms of CPU, its wall unchanged on an idle
    # machine). With the shortest timeout the threads sleep at once; a large product or fit
    # still wakes and uses them. Set before numpy is imported; a user's own value is kept
    os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")
    from .common import use_tidy_help

    app = _app_for(argv)
    use_tidy_help(app)
    with tolerate_closed_stdout():
        code = _main(app, argv)
    if argv is None:  # the console's process, about to end (not a caller's, e.g. a test's)
        # the interpreter's teardown collects every object it still tracks: measured after a
        # 61 s PI run, 0.69 s from the command's end to the process's on the compiled loop (the
        # objects numba made), 0.25 s on the Python one; with them frozen 0.09 s and 0.05 s
        # (what is left: the modules' teardown, atexit's handlers, which still run)
        gc.freeze()
    return code


def _main(app: typer.Typer, argv: list[str] | None) -> int:
    import typer

    from ..store.names import reporting_picks

    try:
        with reporting_picks(lambda line: typer.echo(line, err=True)):
            app(args=argv, prog_name="smaexp", standalone_mode=True)
    except SystemExit as e:
        code = e.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except SmaexpError as err:
        _print_error(err)
        return err.exit_code
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    except OSError as err:  # the system's doing (disk full, I/O error): one line, not a traceback
        from ..fileio import os_reason

        where = f" ({err.filename})" if getattr(err, "filename", None) else ""
        typer.echo(f"error: {os_reason(err)}{where}", err=True)
        return 1
    return 0
