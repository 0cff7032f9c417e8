"""The stored spec.yaml is written with libyaml's emitter where PyYAML has it (a short run's
start-up): the same text as PyYAML's own ``safe_dump`` on every spec the repository ships."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from smaexp.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted(p for p in (ROOT / "experiments").rglob("*.yaml")
               if "name:" in p.read_text(encoding="utf-8") and "reference:" in p.read_text(encoding="utf-8"))


def test_there_are_specs_to_compare():
    assert len(SPECS) >= 20


@pytest.mark.parametrize("path", SPECS, ids=lambda p: str(p.relative_to(ROOT)))
def test_resolved_body_is_pyyamls_safe_dump(path):
    loaded = load_spec(path, [])
    expected = yaml.safe_dump(loaded.spec.model_dump(mode="json"), sort_keys=False, allow_unicode=True)
    assert loaded.resolved_body() == expected
