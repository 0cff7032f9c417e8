"""Real-time figures of a live run against `smaexp fake-rig` (issue 11).

Starts `smaexp fake-rig` in its own process (as a board is its own device), then runs the PI
sinusoid of experiments/rig/sine_pi_rig.yaml against its port REPEATS times for DURATION
seconds at RATE Hz, with the spec's own real-time limits, and prints each run's `realtime`
block and link round trips, their medians, and the machine's load average (the figures depend
on it: on a busy machine the loop waits for a core).

    .venv/bin/python benchmarks/bench_rig.py                  # 3 x 10 s at 100 Hz
    .venv/bin/python benchmarks/bench_rig.py --duration 60 --repeats 2
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from smaexp.run.session import execute  # noqa: E402
from smaexp.spec import load_spec  # noqa: E402

KEYS = ("late_steps", "longest_late_run", "max_lateness_ms", "p50_lateness_ms", "p99_lateness_ms",
        "p99_jitter_ms", "achieved_hz")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rate", type=float, default=100.0)
    args = ap.parse_args()

    rig = subprocess.Popen([sys.executable, "-m", "smaexp", "fake-rig", "--quiet"], stdout=subprocess.PIPE,
                           text=True, cwd=ROOT)
    try:
        port = rig.stdout.readline().split()[1]
        print(f"fake rig on {port}; load average before: {os.getloadavg()}; {os.cpu_count()} cores")
        rows = []
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(args.repeats):
                loaded = load_spec(ROOT / "experiments/rig/sine_pi_rig.yaml",
                                   [f"plant.port={port}", f"duration={args.duration}", f"dt={1 / args.rate}"])
                out = execute(loaded, Path(tmp) / "data")
                m = out.meta
                rt, link = m["realtime"], m["rig"]["link"]
                rows.append({**rt, "rtt_p50_ms": link["rtt_p50_ms"], "rtt_p99_ms": link["rtt_p99_ms"]})
                print(f"run {i + 1}: {m['status']} ({m['reason'] or 'ok'}), {m['n_samples']} rows; "
                      + ", ".join(f"{k} {rows[-1][k]}" for k in KEYS + ("rtt_p50_ms", "rtt_p99_ms"))
                      + f"; load {os.getloadavg()[0]:.2f}")
        print("median: " + ", ".join(f"{k} {statistics.median(r[k] for r in rows):g}"
                                     for k in KEYS + ("rtt_p50_ms", "rtt_p99_ms")))
        print(f"load average after: {os.getloadavg()}")
    finally:
        rig.terminate()
        rig.wait(10)


if __name__ == "__main__":
    main()
