import os
import sys
from pathlib import Path

import pytest
from hypothesis import settings

# Property tests (hypothesis): random examples locally, so that every local run may find a new
# failing input; derandomized when CI=true (the same examples on every CI run, so a red CI is
# reproducible and a rare input cannot fail one CI run in 40). HYPOTHESIS_PROFILE overrides.
settings.register_profile("ci", derandomize=True)
settings.register_profile("dev")
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE")
                      or ("ci" if os.environ.get("CI", "").strip().lower() == "true" else "dev"))

os.environ.setdefault("MPLBACKEND", "Agg")
# no background compilation of the compiled loop (smaexp.compiled.warmup): a run's executor must not
# depend on what ran before it; tests/test_warmup.py turns it on where it tests it
os.environ["SMAEXP_WARMUP"] = "0"
REPO = Path(__file__).resolve().parents[1]

SMALL_SPEC = """\
name: small
seed: 3
duration: 2.0
dt: 0.002
reference: {kind: sine, offset: 8.0, amplitude: 2.0, frequency_hz: 0.5}
plant: {kind: simulated_wire}
controller: {kind: pid_displacement, kp: 4.0, ki: 10.0}
"""


@pytest.fixture
def small_spec(tmp_path: Path) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text(SMALL_SPEC)
    return p


@pytest.fixture
def data_root(tmp_path: Path) -> Path:
    return tmp_path / "data"


def smaexp_cmd() -> list[str]:
    return [sys.executable, "-m", "smaexp"]


@pytest.fixture(autouse=True)
def _one_run_at_a_time():
    """A test that runs a sweep point in this process (run_point, run_shipped) marks it as a
    worker that runs many runs (smaexp.compiled.planning.runs_many); the next test starts
    unmarked, so which loop a run takes does not depend on the tests before it."""
    yield
    from smaexp.compiled import planning
    planning.runs_many(None)
