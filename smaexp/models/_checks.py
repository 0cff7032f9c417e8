"""Argument checks the models share."""

from __future__ import annotations

import math

from smaexp.errors import SpecError


def input_range(value, name: str = "u") -> tuple[float, float]:
    """``value`` as a finite, increasing ``(lo, hi)`` pair, or a SpecError at ``input_range``."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise SpecError(f"input_range must be two numbers ({name}_min, {name}_max), got {value!r}",
                        key="input_range") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise SpecError(f"input_range must be finite with {name}_min < {name}_max, got {value!r}",
                        key="input_range")
    return lo, hi
