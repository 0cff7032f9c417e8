"""What the commands' progress displays share: a bar redrawn in place on stderr, a line of its
own (when stderr is not a terminal), the end of the redrawn line, a wall clock.

Used by ``smaexp run`` (:class:`smaexp.cli.runs.Progress`), ``sweep`` and ``tune``."""

from __future__ import annotations

import sys

#: characters of the bar
WIDTH = 30


def bar(frac: float) -> str:
    """``[####    ]`` for a fraction in [0, 1] (clipped)."""
    frac = min(1.0, max(0.0, frac))
    return f"[{'#' * int(WIDTH * frac):<{WIDTH}}]"


def clock(s: float) -> str:
    """Seconds as ``m:ss`` (``h:mm:ss`` from an hour)."""
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class StderrLine:
    """A progress line on stderr: :meth:`redraw` rewrites it in place, :meth:`line` prints a
    line of its own, :meth:`close` ends a redrawn line (so what follows starts on a new one)."""

    shown = False

    def redraw(self, text: str) -> None:
        sys.stderr.write(f"\r{text}")
        sys.stderr.flush()
        self.shown = True

    @staticmethod
    def line(text: str) -> None:
        sys.stderr.write(text + "\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.shown = False
