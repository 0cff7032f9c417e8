"""The spec's own documentation, read from the schema (so it cannot drift from what validates).

:func:`sections` lists the spec's sections and the kinds each offers; :func:`parameters` lists
one kind's parameters (nested sections as dotted names) with their type, unit, default and
meaning. ``smaexp kinds`` prints them and ``docs/kinds.md`` is :func:`markdown` of all of them.

Where each piece comes from:

- meaning: the pydantic field's ``description`` (for sections mirrored from a plant's parameter
  dataclass, the comment on the dataclass field, see :func:`dataclass_field_docs`);
- unit: an explicit ``unit`` (``json_schema_extra={"unit": ...}``, or ``[unit]`` at the start of
  a dataclass field's comment), else the name's suffix (``_mm`` mm, ``_c`` degC, ``_s`` s,
  ``_v`` V, ...: :data:`SUFFIX_UNITS`). ``ref`` stands for the reference's unit (a controller's
  own: mm for displacement controllers, degC for temperature ones, V for open loop);
- default: the field's default; ``required`` where no default would be meaningful.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import typing
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

__all__ = ["Param", "Kind", "SECTIONS", "sections", "kinds", "find_kind", "parameters", "markdown",
           "readme_list", "with_readme_list", "unit_of", "dataclass_field_docs", "SUFFIX_UNITS"]

#: name suffix -> unit, longest first
SUFFIX_UNITS: tuple[tuple[str, str], ...] = (
    ("_ohm_per_mm", "ohm/mm"), ("_n_per_mm", "N/mm"), ("_mpa_per_c", "MPa/degC"), ("_j_kgk", "J/(kg K)"),
    ("_w_m2k2", "W/(m^2 K^2)"), ("_w_m2k", "W/(m^2 K)"), ("_kg_m3", "kg/m^3"), ("_j_kg", "J/kg"),
    ("_mm_s", "mm/s"), ("_rad_s", "rad/s"), ("_gpa", "GPa"), ("_mpa", "MPa"), ("_ohm", "ohm"),
    ("_hz", "Hz"), ("_deg", "deg"), ("_pct", "%"), ("_mm", "mm"), ("_c", "degC"), ("_s", "s"),
    ("_ms", "ms"), ("_n", "N"), ("_v", "V"), ("_a", "A"), ("_w", "W"), ("_g", "g"),
)

_UNIT_IN_COMMENT = re.compile(r"^\[([^\]]+)\]\s*")


@dataclass(frozen=True)
class Param:
    """One parameter of a kind: dotted ``name``, ``type`` (text), ``unit`` ("" if none),
    ``default`` (text; ``required`` if it has none), ``description``."""

    name: str
    type: str
    unit: str
    default: str
    description: str


@dataclass(frozen=True)
class Kind:
    """One kind of a section: its ``name`` (``kind:`` value; the section's name for sections
    without kinds), ``summary`` (first paragraph of its docstring) and its model class."""

    section: str
    name: str
    summary: str
    model: type


def _sections() -> dict[str, Any]:
    from .plant import Plant
    from .controller import Controller
    from .plant_sim import FaultSection
    from .reference import Reference
    from .schema import OutputsSection, SafetySection, Spec

    return {"spec": Spec, "reference": Reference, "plant": Plant, "controller": Controller,
            "safety": SafetySection, "outputs": OutputsSection, "fault": FaultSection}


#: the sections ``smaexp kinds`` knows (``spec`` = the top-level keys; ``fault`` = one entry of
#: a simulated plant's ``faults:`` list)
SECTIONS = ("spec", "reference", "plant", "controller", "safety", "outputs", "fault")


def _strip(tp: Any) -> Any:
    while typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    return tp


def _members(tp: Any) -> list[type]:
    tp = _strip(tp)
    if typing.get_origin(tp) is typing.Union:
        return [_strip(a) for a in typing.get_args(tp)]
    return [tp]


def _summary(cls: type) -> str:
    doc = inspect.getdoc(cls) or ""
    if cls.__doc__ is None or doc == inspect.getdoc(BaseModel):
        return ""
    return " ".join(doc.split("\n\n")[0].split()).replace("``", "`")


def _kind_name(cls: type) -> str | None:
    f = getattr(cls, "model_fields", {}).get("kind")
    if f is None:
        return None
    args = typing.get_args(_strip(f.annotation))
    return str(args[0]) if len(args) == 1 else None


def kinds(section: str) -> list[Kind]:
    """The kinds of ``section`` (one entry for a section without kinds). Fault kinds come from
    :data:`smaexp.plants.faults.KINDS`."""
    if section not in SECTIONS:
        raise KeyError(section)
    tp = _sections()[section]
    if section == "fault":
        from ..plants import faults
        return [Kind("fault", k, _fault_summary(k), tp) for k in faults.KINDS]
    out = []
    for cls in _members(tp):
        name = _kind_name(cls)
        out.append(Kind(section, name or section, _summary(cls), cls))
    return out


def find_kind(section: str, kind: str | None = None) -> Kind:
    """The kind ``kind`` of ``section`` (the section itself for a section without kinds and no
    ``kind``); an unknown section or kind is a :class:`~smaexp.errors.UsageError` with the
    spec errors' did-you-mean."""
    from ..errors import UsageError
    from .errors_map import suggest

    if section not in SECTIONS:
        raise UsageError(f"unknown section '{section}'{suggest(section, SECTIONS)}; expected one of "
                         f"{', '.join(SECTIONS)}", key="SECTION")
    ks = kinds(section)
    name = section if kind is None else kind
    for k in ks:
        if k.name == name:
            return k
    names = [k.name for k in ks]
    raise UsageError(f"{section} has no kind '{name}'{suggest(name, names)}; expected one of "
                     f"{', '.join(names)}", key="KIND")


def sections() -> dict[str, list[Kind]]:
    return {s: kinds(s) for s in SECTIONS}


def _fault_summary(kind: str) -> str:
    """The effect column of the kinds table in :mod:`smaexp.plants.faults`'s docstring, and the
    parameters the kind takes (from its ``KINDS``)."""
    from ..plants import faults
    req, opt = faults.KINDS[kind]
    effect = ""
    lines = (faults.__doc__ or "").splitlines()
    col = None
    for i, line in enumerate(lines):
        words = line.split()
        if words and words[0] == kind and col is None:
            m = re.search(r"\S+\s+\S.*?\s{2,}(\S)", line)
            col = m.start(1) if m else None
            effect = line[col:].strip() if col else ""
            for nxt in lines[i + 1:]:
                if col and len(nxt) > col and not nxt[:col].strip():
                    effect += " " + nxt.strip()
                else:
                    break
    parts = [effect] if effect else []
    parts.append("needs " + ", ".join(req) if req else "no parameter besides at")
    if opt:
        parts.append("optional " + ", ".join(opt))
    return "; ".join(parts).replace("``", "`")


# ---------------------------------------------------------------------------- one kind

@lru_cache(maxsize=None)
def dataclass_field_docs(dc: type) -> dict[str, str]:
    """The comment written after each field of dataclass ``dc`` (``x: float = 1.0  # meaning``),
    continued on the comment-only lines right below it that start at the same column; ``{}``
    if the source cannot be read."""
    try:
        lines = inspect.getsource(dc).splitlines()
    except (OSError, TypeError):
        return {}
    names = {f.name for f in dataclasses.fields(dc)}
    out: dict[str, str] = {}
    i = 0
    while i < len(lines):
        m = re.match(r"^(\s{4})([A-Za-z_]\w*)\s*:[^#]*#(.*)$", lines[i])
        if m and m.group(2) in names:
            col = lines[i].index("#", len(m.group(1)) + len(m.group(2)))
            text = m.group(3).strip()
            while i + 1 < len(lines) and re.match(rf"^\s{{{col}}}#", lines[i + 1]):
                i += 1
                text += " " + lines[i].strip().lstrip("#").strip()
            out[m.group(2)] = text
        i += 1
    return out


def unit_of(name: str, field: Any, doc: str = "") -> str:
    extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
    if extra.get("unit"):
        return str(extra["unit"])
    m = _UNIT_IN_COMMENT.match(doc or "")
    if m:
        return m.group(1)
    for suffix, unit in SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return ""


def _type_text(tp: Any) -> str:
    tp = _strip(tp)
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        inner = [a for a in args if a is not type(None)]
        if inner and all(isinstance(_strip(a), type) and issubclass(_strip(a), BaseModel) for a in inner):
            return "section, by kind"
        txt = " or ".join(_type_text(a) for a in inner)
        return txt + (" or null" if len(inner) < len(args) else "")
    if origin is Literal:
        return " | ".join(str(a) for a in args)
    if origin is tuple:
        return "[" + ", ".join(_type_text(a) for a in args) + "]"
    if origin is list:
        inner = _type_text(args[0]) if args else "value"
        return "matrix of numbers" if inner == "list of numbers" else f"list of {inner}s".replace("numbers", "numbers")
    if origin is dict:
        return "mapping " + " -> ".join(_type_text(a) for a in args)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        k = _kind_name(tp)
        return f"{k} section" if k else "section"
    return {float: "number", int: "integer", bool: "true | false", str: "text"}.get(tp, getattr(tp, "__name__", str(tp)))


def _constraints(field: Any) -> str:
    out = []
    for m in field.metadata:
        for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="), ("min_length", "min length")):
            v = getattr(m, attr, None)
            if v is not None:
                out.append(f"{sym} {v:g}" if isinstance(v, (int, float)) and attr != "min_length" else f"{sym} {v}")
    return ", ".join(out)


def _default_text(field: Any) -> str:
    if field.default_factory is not None:
        try:
            v = field.default_factory()
        except TypeError:
            return "(computed)"
        if isinstance(v, BaseModel):
            return f"kind {v.kind}" if getattr(v, "kind", None) else "(section defaults)"
        return _value_text(v)
    if field.default is PydanticUndefined:
        return "required"
    return _value_text(field.default)


def _value_text(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value_text(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_value_text(x)}" for k, x in v.items()) + "}"
    return str(v)


def _section_model(tp: Any) -> type | None:
    """The section class of a field that holds one section (possibly optional)."""
    for a in _members(tp):
        if isinstance(a, type) and issubclass(a, BaseModel) and _kind_name(a) is None:
            return a
    return None


def _human(name: str) -> str:
    for suffix, _ in SUFFIX_UNITS:
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    return name.replace("_", " ")


def _from_comment(name: str, comment: str | None) -> str:
    """A mirrored dataclass field's meaning: its comment, led by the field's name in words
    unless the comment already says what it is (``# austenite start ...``)."""
    if comment is None:
        return ""
    text = _UNIT_IN_COMMENT.sub("", comment)
    human = _human(name)
    if not text:
        return human
    first = text.split(";")[0].split("(")[0].lower()
    return text if any(w in first for w in human.split() if len(w) > 2) or name.endswith(("_c",)) and \
        any(w in first for w in ("start", "finish")) else f"{human}: {text}"


def _kinded_members(tp: Any) -> list[type]:
    """The section classes of a union chosen by ``kind`` (empty for anything else)."""
    ms = [a for a in _members(tp) if a is not type(None)]
    if len(ms) > 1 and all(isinstance(a, type) and issubclass(a, BaseModel) and _kind_name(a) for a in ms):
        return ms
    return []


def _docs_for(cls: type) -> dict[str, str]:
    src = getattr(cls, "__mirrors__", None)
    return dataclass_field_docs(src) if src is not None else {}


def parameters(model: type, *, prefix: str = "", reference_unit: str | None = None,
               skip: tuple[str, ...] = ("kind",), nested: bool = True) -> list[Param]:
    """Every parameter of section class ``model``; nested sections flattened as ``a.b``
    (``nested=False``: listed as one line each)."""
    docs = _docs_for(model)
    ref_unit = reference_unit or getattr(model, "reference_unit", None)
    out: list[Param] = []
    if getattr(model, "__pydantic_complete__", True) is False:
        # a section whose annotations name a type defined after it (SumRef's Reference) keeps
        # them as forward references until its validator is built, which import no longer does
        model.model_rebuild()
    for name, f in model.model_fields.items():
        if name in skip:
            continue
        full = f"{prefix}{name}"
        sub = _section_model(f.annotation)
        unit = unit_of(name, f, docs.get(name, ""))
        desc = (f.description or _from_comment(name, docs.get(name))).strip()
        desc = _UNIT_IN_COMMENT.sub("", desc)
        if sub is not None and name != "faults":
            out.append(Param(full, "section", "", _default_text(f), desc or _summary(sub)))
            if nested:
                out += parameters(sub, prefix=full + ".", reference_unit=ref_unit, skip=())
            continue
        kinds_of = _kinded_members(f.annotation)
        if kinds_of and nested:  # a section chosen by kind inside this one (e.g. an actuator)
            names = " | ".join(_kind_name(m) for m in kinds_of)
            out.append(Param(full, f"section, kind: {names}", "", _default_text(f), desc))
            for m in kinds_of:
                for p in parameters(m, prefix=full + ".", reference_unit=ref_unit):
                    out.append(dataclasses.replace(p, description=f"(kind {_kind_name(m)}) {p.description}"))
            continue
        if ref_unit and unit:
            unit = unit.replace("ref", ref_unit) if re.search(r"\bref\b", unit) else unit
        ctext = _constraints(f)
        tp = _type_text(f.annotation)
        if name == "faults":
            tp, desc = "list of fault events", desc or "injected faults, each {kind, at, ...}: see `smaexp kinds fault`"
        out.append(Param(full, tp + (f" ({ctext})" if ctext else ""), unit, _default_text(f), desc))
    return out


def kind_parameters(section: str, kind: str) -> list[Param]:
    """The parameters of ``kind`` in ``section`` (a fault kind: the fields it takes)."""
    for k in kinds(section):
        if k.name == kind:
            if section == "fault":
                from ..plants import faults
                req, opt = faults.KINDS[kind]
                ps = {p.name: p for p in parameters(k.model)}
                return ([ps["at"]] + [dataclasses.replace(ps[n], default="required") for n in req]
                        + [ps[n] for n in opt])
            return parameters(k.model, nested=section != "spec")
    raise KeyError(kind)


# ---------------------------------------------------------------------------- the reference page

def _md(s: str) -> str:
    return s.replace("|", "\\|")


def markdown() -> str:
    """docs/kinds.md: every section, every kind, every parameter (``smaexp kinds --markdown``)."""
    out = ["# Spec reference: sections, kinds and their parameters", "",
           "Generated from the schema by `smaexp kinds --markdown` (do not edit by hand; "
           "`tests/test_kinds.py` checks that it is current). `smaexp kinds SECTION KIND` prints "
           "the same for one kind.", "",
           "Units: `ref` is the reference's unit (mm for displacement controllers, degC for "
           "temperature ones, V for open loop); `sensor` is the sensor's channel unit (degC for "
           "the thermocouple, mm for the LVDT). A default of `required` means the key must be given.", ""]
    for section in SECTIONS:
        ks = kinds(section)
        out += [f"## {section}", ""]
        for k in ks:
            title = f"`{section}: {{kind: {k.name}}}`" if k.name != section else f"`{section}`"
            if section == "spec":
                title = "top-level keys"
            elif section == "fault":
                title = f"`faults: [{{kind: {k.name}, ...}}]`"
            out += [f"### {title}", ""]
            if k.summary:
                out += [k.summary, ""]
            ps = kind_parameters(section, k.name)
            out += ["| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
            out += [f"| `{p.name}` | {_md(p.type)} | {_md(p.unit)} | {_md(p.default)} | {_md(p.description)} |"
                    for p in ps]
            out.append("")
    return "\n".join(out)


# ---------------------------------------------------------------------------- the README's list

README_BEGIN = "<!-- kinds: generated from the schema (python -m smaexp.spec.describe README.md) -->"
README_END = "<!-- /kinds -->"


def readme_list() -> str:
    """The README's list of every section's kinds, between :data:`README_BEGIN` and
    :data:`README_END` (``tests/test_kinds.py`` checks that the README holds it)."""
    out = [README_BEGIN]
    for section, ks in sections().items():
        if ks[0].name == section:
            continue
        where = "faults (`faults: [...]`)" if section == "fault" else f"{section} (`{section}: {{kind: ...}}`)"
        out.append(f"- {where}: " + ", ".join(f"`{k.name}`" for k in ks))
    out.append(README_END)
    return "\n".join(out)


def with_readme_list(text: str) -> str:
    """``text`` (a README) with its generated list replaced by the current :func:`readme_list`."""
    start, end = text.find(README_BEGIN), text.find(README_END)
    if start < 0 or end < start:
        raise ValueError(f"no {README_BEGIN} ... {README_END} block")
    return text[:start] + readme_list() + text[end + len(README_END):]


if __name__ == "__main__":  # python -m smaexp.spec.describe README.md: refresh the README's list
    import sys
    from pathlib import Path

    for name in sys.argv[1:]:
        f = Path(name)
        f.write_text(with_readme_list(f.read_text()))
