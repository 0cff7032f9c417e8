"""The common base of every spec section: unknown keys are errors; ``kind`` selects the class."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, model_validator


def _wants_bool(annotation: Any) -> bool:
    import typing
    if annotation is bool:
        return True
    return any(_wants_bool(a) for a in typing.get_args(annotation))


class Section(BaseModel):
    # defer_build: a section's validator is built with the spec's, once, when the first spec is
    # validated, not once more for each of the ~50 sections at import (`smaexp run` of a 1 s
    # spec: ~0.05 s less start-up, interleaved runs)
    model_config = ConfigDict(extra="forbid", validate_default=True, frozen=False, defer_build=True)

    @model_validator(mode="before")
    @classmethod
    def _no_bools_for_numbers(cls, data: Any) -> Any:
        """YAML reads ``yes``/``true`` as booleans, which pydantic would take as 1 for a number.
        A gain of ``true`` is a mistake: hand it on as the text it was, so that the field's own
        check reports it at its key and line, with the other problems."""
        if isinstance(data, dict) and any(isinstance(v, bool) for v in data.values()):
            data = dict(data)
            for name, f in cls.model_fields.items():
                v = data.get(name)
                if isinstance(v, bool) and not _wants_bool(f.annotation):
                    data[name] = str(v).lower()
        return data

    def kwargs(self, *, exclude: set[str] = frozenset()) -> dict[str, Any]:
        """The section's fields as constructor keyword arguments (without ``kind``)."""
        return {k: getattr(self, k) for k in type(self).model_fields if k != "kind" and k not in exclude}


def param(default: Any = ..., *, unit: str | None = None, **kw: Any) -> Any:
    """A pydantic ``Field`` with a ``unit`` (``json_schema_extra``), read by
    :mod:`smaexp.spec.describe` (``smaexp kinds``). ``unit="ref"``: the reference's unit (mm,
    degC or V, by controller); ``"1"``: dimensionless. Without a unit, the field name's suffix
    (``_mm``, ``_c``, ``_s``, ...) gives it."""
    from pydantic import Field

    if unit is not None:
        kw["json_schema_extra"] = {**(kw.get("json_schema_extra") or {}), "unit": unit}
    return Field(default, **kw)
