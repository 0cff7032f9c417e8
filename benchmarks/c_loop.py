"""The plain C loop that bench_scale.py measures smaexp against (issue 20): build, run, factor.

    .venv/bin/python benchmarks/c_loop.py [--repeats 5]

``c_loop/pi_sine.c`` does the work per step of the PI sine at 1 kHz (reference, two noisy
sensors, PID, safety checks, heat balance, cosine kinetics with a reversal stack, eleven
float64 columns written a block at a time; its header says what and how). It is built with
the system's C compiler (``$CC``, else ``cc``, at ``-O2``) into a temporary folder, run for
61 s and 601 s of simulated time in child processes, and its real-time factor is taken as
smaexp's is: 540 s over the difference of the median wall times, so process start-up cancels.

Each timed run writes a new file, removed after its timing (as each smaexp run writes a new run
folder): a run that overwrote the previous run's file paid for freeing that file's pages at its
``fopen``. Measured with the file reused, interleaved 61 s / 601 s: the 61 s run 49.9 ms
(median of 7) against 18.4 ms with a new file, the 601 s run 158.8 against 144.6 ms (it freed
a 61 s file), so the difference shrank and the yardstick read 4960x instead of 4280x.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SOURCE = Path(__file__).resolve().parent / "c_loop" / "pi_sine.c"
SHORT, LONG = 61.0, 601.0


def build(folder: Path) -> Path | None:
    """The compiled yardstick in ``folder``, or None (with a note on stderr) without a compiler."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        print("note: no C compiler (cc, gcc or $CC): the C loop is not measured", file=sys.stderr)
        return None
    exe = folder / "pi_sine"
    proc = subprocess.run([cc, "-O2", "-o", str(exe), str(SOURCE), "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        print(f"note: the C loop did not build ({cc}): {proc.stderr.strip()[:400]}", file=sys.stderr)
        return None
    return exe


def settle() -> None:
    """Write back the page cache's dirty pages before a timed run: a 601 s run leaves some 50-100
    MB of them, which the kernel would write back during the next run and charge to it."""
    if hasattr(os, "sync"):
        os.sync()


def _wall(exe: Path, duration: float, out: Path) -> float:
    """Wall time of one run writing the new file ``out``, which is removed after the timing
    (module docstring: a reused file's pages would be freed inside the next timed run)."""
    out.unlink(missing_ok=True)
    settle()
    t0 = time.perf_counter()
    subprocess.run([str(exe), f"{duration:g}", str(out)], check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    out.unlink()
    return wall


def measure(repeats: int = 5) -> dict | None:
    """``{"factor", "short_s", "long_s", "repeats", "pairs"}`` of the C loop (medians; ``pairs``:
    the factor of each interleaved pair of runs), or None."""
    with tempfile.TemporaryDirectory(prefix="smaexp-cloop-") as tmp:
        folder = Path(tmp)
        exe = build(folder)
        if exe is None:
            return None
        out = folder / "columns.bin"
        _wall(exe, 1.0, out)   # the executable in the page cache
        walls: dict[float, list[float]] = {SHORT: [], LONG: []}
        for _ in range(repeats):   # interleaved, so a change of load hits both lengths alike
            for d in (SHORT, LONG):
                walls[d].append(_wall(exe, d, out))
    short, long_ = statistics.median(walls[SHORT]), statistics.median(walls[LONG])
    diff = long_ - short
    factor = (LONG - SHORT) / diff if diff > 0 else float("inf")
    # each interleaved pair's own factor: the spread between repeats
    pairs = [(LONG - SHORT) / (b - a) if b > a else float("inf") for a, b in zip(walls[SHORT], walls[LONG])]
    return {"factor": factor, "short_s": short, "long_s": long_, "repeats": repeats, "pairs": pairs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    res = measure(args.repeats)
    if res is None:
        raise SystemExit(1)
    print(f"C loop (PI sine's work per step, 1 kHz): {res['factor']:.0f}x real time end to end "
          f"(61 s in {res['short_s'] * 1e3:.1f} ms, 601 s in {res['long_s'] * 1e3:.1f} ms, "
          f"medians of {res['repeats']})")


if __name__ == "__main__":
    main()
