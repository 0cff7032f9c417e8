"""The common base of every spec section: unknown keys are errors; ``kind`` selects the class."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True, frozen=False)

    def kwargs(self, *, exclude: set[str] = frozenset()) -> dict[str, Any]:
        """The section's fields as constructor keyword arguments (without ``kind``)."""
        return {k: getattr(self, k) for k in type(self).model_fields if k != "kind" and k not in exclude}
